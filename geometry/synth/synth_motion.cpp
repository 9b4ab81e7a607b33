#include "geometry/synth/synth_motion.hpp"

#include <algorithm>
#include <cmath>

#include "geometry/synth/seeded_random.hpp"
#include "geometry/body/body_loader.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/body/retarget.hpp"
#include "geometry/body/rotation.hpp"

namespace ctrlavatar {

using geometry::SmplxModel;
using geometry::SmplxMotion;
using geometry::SmplxPose;

namespace {

constexpr double kPi = 3.14159265358979323846;

double smoothstep(double a, double b, double x) {
  const double t = std::clamp((x - a) / (b - a), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

Eigen::Matrix3d rx(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix(); }
Eigen::Matrix3d ry(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix(); }
Eigen::Matrix3d rz(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }

void set_joint(SmplxPose& p, int smplx_joint, const Eigen::Matrix3d& r) {
  p.body.row(smplx_joint - 1) = geometry::axis_angle_from_matrix(r).transpose();
}

// The height of the lower ankle of `pose` on the skeleton (Y-up).
double lowest_ankle(const SmplxModel& skel, const SmplxPose& pose) {
  geometry::SmplxPoseOptions o;
  o.flat_hand_mean = true;
  const auto sp = geometry::smplx_skeleton_pose(skel, skel.body, pose, o);
  const auto world = geometry::forward_kinematics(skel.body, geometry::local_matrices(skel.body, sp));
  return std::min(world[7](1, 3), world[8](1, 3));
}

}  // namespace

SmplxMotion builtin_motion(size_t frames, uint64_t seed, const SmplxModel& skel) {
  uint64_t st = seed ^ 0xC0FFEEull;
  double amp[8], phase[12];
  for (double& a : amp) a = 1.0 + 0.1 * (2 * geometry::splitmix64_uniform(st) - 1);
  for (double& p : phase) p = 2 * kPi * geometry::splitmix64_uniform(st);
  SmplxMotion m;
  m.fps = 10.0;
  m.source = "built-in sequence (walk, arm raise, squat)";
  const double rest_ankle = lowest_ankle(skel, SmplxPose{});
  for (size_t f = 0; f < frames; ++f) {
    const double t = frames > 1 ? static_cast<double>(f) / static_cast<double>(frames - 1) : 0.0;
    SmplxPose p;
    if (frames == 1) {
      m.frames.push_back(p);
      break;
    }
    const double walk = 1.0 - smoothstep(0.35, 0.55, t);
    const double squat = smoothstep(0.5, 1.0, t);
    const double psi = 2 * kPi * 2 * t / 0.4;   // two strides over the first 40%
    const double deep = std::min(1.0, amp[1]);  // the squat never passes 90° hips, 110° knees
    const double hip_l = -0.45 * amp[0] * std::sin(psi) * walk - 1.57 * deep * squat;
    const double hip_r = 0.45 * amp[0] * std::sin(psi) * walk - 1.57 * deep * squat;
    const double knee_l = 0.7 * amp[2] * std::max(0.0, std::sin(psi + 1.2)) * walk + 1.92 * deep * squat;
    const double knee_r =
        0.7 * amp[2] * std::max(0.0, std::sin(psi + 1.2 + kPi)) * walk + 1.92 * deep * squat;
    set_joint(p, 1, rx(hip_l));
    set_joint(p, 2, rx(hip_r));
    set_joint(p, 4, rx(knee_l));
    set_joint(p, 5, rx(knee_r));
    set_joint(p, 7, rx(-(hip_l + knee_l) * 0.8));  // feet roughly flat
    set_joint(p, 8, rx(-(hip_r + knee_r) * 0.8));
    set_joint(p, 3, rx(0.3 * squat));  // lean into the squat
    set_joint(p, 6, rx(0.1 * squat));
    set_joint(p, 15,
              ry(0.3 * std::sin(2 * kPi * t + phase[0])) * rx(0.1 * std::sin(2 * kPi * 1.3 * t + phase[1])));
    // Arms: down at the sides while walking (swinging against the legs), up through the T-pose,
    // forward for balance in the squat; the elbows bend steadily to 120°.
    const double down = 1.2 * (1.0 - smoothstep(0.25, 0.6, t));
    const double forward = 1.2 * amp[4] * smoothstep(0.6, 1.0, t);
    const double swing = 0.35 * amp[5] * std::sin(psi) * walk;
    set_joint(p, 16, ry(-forward) * rx(swing) * rz(-down));
    set_joint(p, 17, ry(forward) * rx(-swing) * rz(down));
    const double elbow = 2.094 * t * std::min(1.0, amp[6]) + 0.2 * walk;  // never past 120°
    set_joint(p, 18, ry(-elbow));
    set_joint(p, 19, ry(elbow));
    // Face: the jaw opens and closes, the expression coefficients drift.
    p.jaw = Eigen::Vector3d(0.3 * amp[7] * (0.5 - 0.5 * std::cos(2 * kPi * 1.5 * t)), 0, 0);
    p.expression = Eigen::VectorXd(10);
    for (int k = 0; k < 10; ++k)
      p.expression[k] = 1.2 * std::sin(2 * kPi * (0.6 + 0.15 * k) * t + phase[2 + k]);
    p.transl.y() = rest_ankle - lowest_ankle(skel, p);
    m.frames.push_back(p);
  }
  return m;
}

SmplxMotion load_motion(const std::filesystem::path& path, std::optional<geometry::UpAxis> up,
                        const SmplxModel& skel) {
  geometry::MotionLoadOptions o;
  o.up = up;
  SmplxMotion m = geometry::load_smplx_motion(path, skel, o);
  // To Y-up metres about the rest pelvis J0: C·(R(x − J0) + J0 + t) = (C·R)(x − J0) + J0 + t'.
  const Eigen::Vector3d j0 = skel.body.joints[0].rest.translation * skel.body.metres_per_unit;
  for (auto& p : m.frames) {
    const Eigen::Matrix3d c = geometry::up_axis_change(p.frame.up, geometry::UpAxis::Y);
    const Eigen::Vector3d t = p.transl * p.frame.metres_per_unit;
    p.global_orient = geometry::axis_angle_from_matrix(c * geometry::rodrigues(p.global_orient));
    p.transl = c * j0 + c * t - j0;
    p.frame = geometry::PoseFrame{};
  }
  return m;
}

SmplxMotion pick_frames(const SmplxMotion& motion, size_t count) {
  if (count == 0 || motion.frames.size() <= count) return motion;
  SmplxMotion out;
  out.source = motion.source;
  for (size_t i = 0; i < count; ++i) {
    const size_t f = count > 1 ? (i * (motion.frames.size() - 1)) / (count - 1) : 0;
    out.frames.push_back(motion.frames[f]);
  }
  out.fps = motion.fps > 0 && count > 1
                ? motion.fps * static_cast<double>(count - 1) / static_cast<double>(motion.frames.size() - 1)
                : 0;
  return out;
}

}  // namespace ctrlavatar
