#pragma once
// A SMPL-X pose (one frame of parameters) and how it drives a SMPL-X-layout body. The frame the
// parameters were captured in is part of the pose: global_orient of a Z-up capture lays a Y-up
// body on its back unless the frame change is applied, so posing always converts explicitly.
#include <Eigen/Core>

#include <string>
#include <vector>

#include "geometry/body/body_model.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/body/smplx_model.hpp"

namespace ctrlavatar::geometry {

struct PoseFrame {
  UpAxis up = UpAxis::Y;
  double metres_per_unit = 1.0;
};

struct SmplxPose {
  Eigen::Vector3d global_orient = Eigen::Vector3d::Zero();  // axis-angle of joint 0
  Eigen::Vector3d transl = Eigen::Vector3d::Zero();
  Eigen::Matrix<double, 21, 3, Eigen::RowMajor> body =
      Eigen::Matrix<double, 21, 3, Eigen::RowMajor>::Zero();  // joints 1–21
  Eigen::Vector3d jaw = Eigen::Vector3d::Zero(), left_eye = Eigen::Vector3d::Zero(),
                  right_eye = Eigen::Vector3d::Zero();
  // 45 axis-angle values (15 joints × 3) each, or PCA coefficients when hands_pca is set.
  Eigen::VectorXd left_hand = Eigen::VectorXd::Zero(45), right_hand = Eigen::VectorXd::Zero(45);
  bool hands_pca = false;
  Eigen::VectorXd expression;  // may be empty (neutral)
  Eigen::VectorXd betas;       // may be empty (mean shape)
  PoseFrame frame;

  // From the 165-value full-pose layout: [0:3] global_orient, [3:66] body, [66:69] jaw,
  // [69:75] eyes, [75:120] left hand, [120:165] right hand.
  static SmplxPose from_full_pose(const double* values);
};

struct SmplxMotion {
  std::vector<SmplxPose> frames;
  double fps = 0.0;  // 0 when the file does not say
  std::string source;
};

struct SmplxPoseOptions {
  // SMPL-X's flat_hand_mean: when false (the smplx default) the hand PCA mean is added to the hand
  // pose, whether it is given as PCA coefficients or as axis-angle.
  bool flat_hand_mean = false;
};

// The 55 joint axis-angle rotations (rows) of a pose; throws std::invalid_argument for PCA hands
// on a model without hand components or more coefficients than components.
Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> smplx_joint_rotations(
    const SmplxModel& model, const SmplxPose& pose, const SmplxPoseOptions& options = {});
// The skeleton pose for `shaped` (the model with this pose's betas baked in): rotations, the
// root translation transl + rest, and world = the change from the pose's frame to the model's.
SkeletonPose smplx_skeleton_pose(const SmplxModel& model, const BodyModel& shaped, const SmplxPose& pose,
                                 const SmplxPoseOptions& options = {});
// Shape, expression, correctives, FK and LBS in one call, in the model's frame.
PosedBody pose_smplx(const SmplxModel& model, const SmplxPose& pose, const SmplxPoseOptions& options = {});

}  // namespace ctrlavatar::geometry
