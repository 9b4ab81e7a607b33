#pragma once
// Host reference forward kinematics and linear blend skinning, in double precision. The device
// kernels (geometry/deform/device_kinematics, kernels/deform_lbs.cl) are checked against these
// (tests/geometry/deform/kinematics_test.cpp, lbs_test.cpp).
#include <Eigen/Core>
#include <Eigen/StdVector>

#include <optional>
#include <vector>

#include "geometry/body/body_model.hpp"

namespace ctrlavatar::geometry {

using Matrices4 = std::vector<Eigen::Matrix4d, Eigen::aligned_allocator<Eigen::Matrix4d>>;

// A pose of any rig: per joint, the local translation / rotation / scale that replace the rest
// ones; a component left empty keeps the rest value. Sized to the model's joints (or empty = rest).
struct SkeletonPose {
  std::vector<std::optional<Eigen::Vector3d>> translation;
  std::vector<std::optional<Eigen::Matrix3d>> rotation;
  std::vector<std::optional<Eigen::Vector3d>> scale;
  // Applied on top of everything: takes the posed model into the caller's frame.
  Eigen::Matrix4d world = Eigen::Matrix4d::Identity();

  static SkeletonPose rest(size_t joint_count);
};

// Joints ordered so that every parent comes before its children (throws on cycles).
std::vector<int> parents_first_order(const BodyModel& model);
// The local matrices of a pose (rest where the pose says nothing).
Matrices4 local_matrices(const BodyModel& model, const SkeletonPose& pose);
// World (model-frame) matrix of every joint.
Matrices4 forward_kinematics(const BodyModel& model, const Matrices4& locals);
// T_j = world_j · inverse_bind_j.
Matrices4 skinning_transforms(const BodyModel& model, const Matrices4& world);
// x_v = Σ_j w_vj T_j [rest_v; 1].
Vertices linear_blend_skinning(const BodyModel& model, const Vertices& rest, const Matrices4& transforms);

// rest + Σ_k directions(:, k) · coefficients(k) over the first coefficients.size() shapes (fewer
// coefficients than shapes: the rest count as zero; more: throws std::invalid_argument).
Vertices apply_blend_shapes(const Vertices& rest, const BlendShapes& shapes,
                            const Eigen::VectorXd& coefficients);

// The model with identity (shape) and expression coefficients baked into its template. With a
// joint regressor, rest translations and inverse bind matrices follow the new template.
BodyModel shaped_model(const BodyModel& model, const Eigen::VectorXd& shape_coefficients,
                       const Eigen::VectorXd& expression_coefficients = {});
// Rest joint positions (joints × 3): regressor · vertices when the model has a regressor, else the
// translations of the rest world matrices.
Vertices rest_joint_positions(const BodyModel& model);

// The pose-corrective feature of SMPL-X: (R_j − I) row-major for joints 1…J−1 (9 per joint), from
// the rotation parts of the local matrices.
Eigen::VectorXd pose_corrective_feature(const Matrices4& locals);

struct PosedBody {
  Vertices vertices;
  Matrices4 joint_world;  // including pose.world
};
// Full posing: pose correctives from the pose's rotations (if the model has them; rotations are
// relative to identity rest rotations, as in SMPL-X), then FK and LBS, then pose.world.
PosedBody pose_body(const BodyModel& model, const SkeletonPose& pose);

}  // namespace ctrlavatar::geometry
