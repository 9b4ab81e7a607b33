// Conditions, joint worlds and motions for driving an avatar (see avatar_motion.hpp).
#include "geometry/avatar/avatar_motion.hpp"

#include <cmath>
#include <sstream>

#include "geometry/avatar/avatar_model.hpp"
#include "geometry/body/body_loader.hpp"
#include "geometry/body/retarget.hpp"
#include "geometry/io/load_error.hpp"

namespace ctrlavatar::geometry {

std::vector<float> avatar_pose_condition(const SmplxPose& pose) {
  std::vector<float> body_pose(kBodyPoseWidth), expression(kExpressionWidth, 0.0f);
  for (int j = 0; j < 21; ++j)
    for (int a = 0; a < 3; ++a) body_pose[size_t(3 * j + a)] = float(pose.body(j, a));
  for (Eigen::Index e = 0; e < pose.expression.size() && size_t(e) < kExpressionWidth; ++e)
    expression[size_t(e)] = float(pose.expression(e));
  return pose_condition(body_pose, expression);
}

Matrices4 avatar_joint_worlds(const CanonicalBody& b, const SmplxPose& pose) { return b.joint_worlds(pose); }

AvatarMotion load_avatar_motion(const LoadedAvatar& avatar, const AvatarMotionRequest& r) {
  AvatarMotion out;
  const std::string where = r.file.empty() ? std::string("canonical pose") : r.file.string();
  SmplxMotion m;
  if (r.file.empty()) {
    m.frames.push_back(avatar.body.canonical_pose);
    m.source = "canonical pose";
  } else {
    if (!std::filesystem::is_regular_file(r.file)) throw LoadError(where, "", "no such file");
    MotionLoadOptions mo;
    mo.up = r.up;
    m = load_smplx_motion(r.file, *avatar.body.pose_skeleton, mo);
    if (m.frames.empty()) throw LoadError(where, "frames", "the motion has no frames");
  }
  out.file_frames = m.frames.size();
  out.file_states_fps = m.fps > 0;
  out.file_fps = m.fps > 0 ? m.fps : r.fallback_fps;
  m.fps = out.file_fps;
  // One shape: the avatar's (the motion's own betas describe another person).
  for (auto& f : m.frames) f.betas = avatar.body.canonical_pose.betas;
  // A rig's poses move its root in metres of the rig: a motion of the skeleton travels as far
  // scaled to the rig's bone lengths (as synth makes a rig subject's poses).
  if (!r.file.empty() && avatar.body.rig_driven() && !r.own_poses)
    for (auto& f : m.frames) f.transl *= avatar.body.rig_translation_scale;
  if (r.fps > 0 && std::abs(r.fps - m.fps) > 1e-9 && m.frames.size() > 1) m = resample(m, r.fps);
  if (r.fps > 0) m.fps = r.fps;
  out.resampled_frames = m.frames.size();
  const size_t last = r.last ? *r.last : m.frames.size();
  if (r.first >= last || last > m.frames.size())
    throw LoadError(where, "frames",
                    "the range " + std::to_string(r.first) + ":" + std::to_string(last) +
                        " is empty or beyond the " + std::to_string(m.frames.size()) + " frames at " +
                        std::to_string(m.fps) + " fps");
  out.first = r.first;
  out.motion.fps = m.fps;
  out.motion.source = m.source;
  out.motion.frames.assign(m.frames.begin() + long(r.first), m.frames.begin() + long(last));
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(2);
  s << where << ": " << out.file_frames << " frames at " << out.file_fps << " fps"
    << (out.file_states_fps || r.file.empty() ? "" : " (the file does not say; assumed)") << " ("
    << double(out.file_frames) / out.file_fps << " s)";
  if (out.resampled_frames != out.file_frames || std::abs(m.fps - out.file_fps) > 1e-9)
    s << ", resampled to " << out.resampled_frames << " at " << m.fps << " fps";
  s << "; kept frames " << r.first << ":" << last << " (" << out.motion.frames.size() << ", "
    << double(out.motion.frames.size()) / m.fps << " s)";
  out.summary = s.str();
  return out;
}

}  // namespace ctrlavatar::geometry
