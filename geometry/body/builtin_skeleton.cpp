#include "geometry/body/builtin_skeleton.hpp"

#include <algorithm>
#include <array>

namespace ctrlavatar::geometry {

namespace {

// Left-side and centre joint positions (metres); the right side mirrors x.
struct Placed {
  const char* name;
  double x, y, z;
};

// T-pose: arms along ±X at shoulder height, palms down, fingers along the arm, thumbs forward.
const Placed kLeftAndCentre[] = {
    {"pelvis", 0, 0.90, 0},
    {"left_hip", 0.10, 0.86, 0},
    {"spine1", 0, 0.98, -0.01},
    {"left_knee", 0.10, 0.46, 0.01},
    {"spine2", 0, 1.10, 0.0},
    {"left_ankle", 0.10, 0.08, -0.02},
    {"spine3", 0, 1.22, 0.01},
    {"left_foot", 0.10, 0.01, 0.11},
    {"neck", 0, 1.42, -0.01},
    {"left_collar", 0.03, 1.36, 0.03},
    {"head", 0, 1.53, 0.01},
    {"left_shoulder", 0.17, 1.37, 0},
    {"left_elbow", 0.42, 1.37, -0.01},
    {"left_wrist", 0.66, 1.37, 0},
    {"jaw", 0, 1.49, 0.05},
    {"left_eye", 0.032, 1.58, 0.08},
    // Fingers: knuckle (1), middle (2) and end (3) joints, 2.2–2.3 cm apart and fanning out slightly, so
    // the built-in body's 1.6 cm fingers keep 6–7 mm gaps.
    {"left_index1", 0.750, 1.370, 0.033},
    {"left_index2", 0.790, 1.368, 0.035},
    {"left_index3", 0.815, 1.366, 0.036},
    {"left_middle1", 0.755, 1.370, 0.010},
    {"left_middle2", 0.800, 1.368, 0.0105},
    {"left_middle3", 0.828, 1.366, 0.011},
    {"left_pinky1", 0.740, 1.368, -0.035},
    {"left_pinky2", 0.772, 1.366, -0.038},
    {"left_pinky3", 0.792, 1.364, -0.040},
    {"left_ring1", 0.750, 1.369, -0.013},
    {"left_ring2", 0.792, 1.367, -0.0145},
    {"left_ring3", 0.818, 1.365, -0.016},
    {"left_thumb1", 0.685, 1.360, 0.030},
    {"left_thumb2", 0.710, 1.358, 0.055},
    {"left_thumb3", 0.731, 1.356, 0.076},
};

}  // namespace

SmplxModel builtin_smplx_skeleton() {
  static const std::array<int, kSmplxJointCount> parents = {
      -1, 0,  0,  0,  1,  2,  3,  4,  5,  6,  7,  8,  9,  9,  9,  12, 13, 14, 16,
      17, 18, 19, 15, 15, 15, 20, 25, 26, 20, 28, 29, 20, 31, 32, 20, 34, 35, 20,
      37, 38, 21, 40, 41, 21, 43, 44, 21, 46, 47, 21, 49, 50, 21, 52, 53};
  const auto& names = smplx_joint_names();
  std::vector<Eigen::Vector3d> p(kSmplxJointCount, Eigen::Vector3d::Zero());
  for (const Placed& j : kLeftAndCentre) {
    const std::string n = j.name;
    const auto at = [&](const std::string& name) {
      return static_cast<size_t>(std::find(names.begin(), names.end(), name) - names.begin());
    };
    p[at(n)] = Eigen::Vector3d(j.x, j.y, j.z);
    if (n.rfind("left_", 0) == 0) p[at("right_" + n.substr(5))] = Eigen::Vector3d(-j.x, j.y, j.z);
  }
  SmplxModel m;
  BodyModel& b = m.body;
  b.name = "builtin-skeleton";
  b.up = UpAxis::Y;
  b.metres_per_unit = 1.0;
  b.joints.resize(kSmplxJointCount);
  for (size_t j = 0; j < b.joints.size(); ++j) {
    Joint& jt = b.joints[j];
    jt.name = names[j];
    jt.parent = parents[j];
    jt.rest.translation =
        p[j] - (jt.parent >= 0 ? p[static_cast<size_t>(jt.parent)] : Eigen::Vector3d::Zero());
    jt.inverse_bind.topRightCorner<3, 1>() = -p[j];  // rest rotations are identity, as in SMPL-X
  }
  return m;
}

}  // namespace ctrlavatar::geometry
