#include "host/stages/view.hpp"

#include <stdexcept>

#include "geometry/body/body_loader.hpp"
#include "geometry/body/builtin_skeleton.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/body/rig_posing.hpp"
#include "geometry/io/load_error.hpp"

namespace ctrlavatar::geometry {

namespace {

SmplxPose pick_frame(const SmplxMotion& m, size_t frame, const std::string& file) {
  if (frame >= m.frames.size())
    throw LoadError(
        file, "frame",
        "frame " + std::to_string(frame) + " requested, the file has " + std::to_string(m.frames.size()));
  return m.frames[frame];
}

}  // namespace

BodyView render_body_view(const BodyViewRequest& r) {
  if (!r.pose.empty() && r.joint_map.empty()) {
    const std::string ext = r.body.extension().string();
    if (ext == ".glb" || ext == ".gltf")
      throw std::invalid_argument(
          "posing a glTF body from a pose file needs a SMPL-X → rig joint map (joint_map); "
          "or pose it by its own animation (animation_time)");
  }
  BodyLoadOptions load;
  load.skin = r.skin;
  load.joint_map = r.joint_map;
  const LoadedBody loaded = load_body(r.body, load);
  MotionLoadOptions motion;
  motion.up = r.pose_up;
  BodyView out;
  std::string what = "rest pose";
  PosedBody posed;
  if (loaded.smplx_layout()) {
    SmplxPose pose;
    if (!r.pose.empty()) {
      pose = pick_frame(load_smplx_motion(r.pose, *loaded.smplx, motion), r.frame, r.pose.string());
      what = r.pose.filename().string() + " frame " + std::to_string(r.frame);
    }
    SmplxPoseOptions po;
    po.flat_hand_mean = r.flat_hand_mean;
    posed = pose_smplx(*loaded.smplx, pose, po);
  } else {
    SkeletonPose pose = SkeletonPose::rest(loaded.body.joint_count());
    if (!r.pose.empty()) {
      // SMPL-X motion on the built-in SMPL-X skeleton, carried over to the rig bone by bone.
      const SmplxModel skeleton = builtin_smplx_skeleton();
      const SmplxPose sp = pick_frame(load_smplx_motion(r.pose, skeleton, motion), r.frame, r.pose.string());
      RigRetargetOptions retarget;
      retarget.scale_translation = r.scale_translation;
      pose = rig_pose_from_smplx(skeleton, sp, loaded.body, loaded.joint_map, retarget);
      what = r.pose.filename().string() + " frame " + std::to_string(r.frame) + " through " +
             r.joint_map.filename().string();
    } else if (r.animation_time >= 0) {
      if (loaded.animations.empty())
        throw LoadError(r.body.string(), "animations", "the file has no animation to sample");
      pose = loaded.animations[0].sample(loaded.body, r.animation_time);
      what = loaded.animations[0].name + " at " + std::to_string(r.animation_time) + " s";
    }
    posed = pose_rig(loaded.body, pose);  // the one posing of a rig (geometry/body/rig_posing.hpp)
  }
  out.image = render_preview(loaded.body, posed.vertices, r.image);
  out.vertices = std::move(posed.vertices);
  out.summary = loaded.body.name + " (" + std::to_string(loaded.body.vertex_count()) + " vertices), " + what;
  return out;
}

}  // namespace ctrlavatar::geometry
