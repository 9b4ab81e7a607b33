#include "geometry/body/smplx_pose.hpp"

#include <algorithm>
#include <stdexcept>

#include "geometry/body/rotation.hpp"

namespace ctrlavatar::geometry {

SmplxPose SmplxPose::from_full_pose(const double* v) {
  SmplxPose p;
  p.global_orient = Eigen::Vector3d(v[0], v[1], v[2]);
  for (int j = 0; j < 21; ++j) p.body.row(j) = Eigen::RowVector3d(v[3 + 3 * j], v[4 + 3 * j], v[5 + 3 * j]);
  p.jaw = Eigen::Vector3d(v[66], v[67], v[68]);
  p.left_eye = Eigen::Vector3d(v[69], v[70], v[71]);
  p.right_eye = Eigen::Vector3d(v[72], v[73], v[74]);
  p.left_hand = Eigen::Map<const Eigen::VectorXd>(v + 75, 45);
  p.right_hand = Eigen::Map<const Eigen::VectorXd>(v + 120, 45);
  return p;
}

namespace {

Eigen::VectorXd full_hand(const HandPca& pca, const Eigen::VectorXd& values, bool is_pca, bool flat_hand_mean,
                          const char* side) {
  Eigen::VectorXd aa;
  if (is_pca) {
    if (pca.empty())
      throw std::invalid_argument(std::string("PCA ") + side +
                                  " hand pose, but the model has no hand components");
    if (values.size() > pca.components.rows())
      throw std::invalid_argument(std::to_string(values.size()) + " PCA coefficients for the " + side +
                                  " hand, the model has " + std::to_string(pca.components.rows()) +
                                  " components");
    aa = pca.components.topRows(values.size()).transpose() * values;
  } else {
    if (values.size() != 45)
      throw std::invalid_argument(std::string("the ") + side + " hand pose needs 45 axis-angle values");
    aa = values;
  }
  if (!flat_hand_mean && !pca.empty()) aa += pca.mean;
  return aa;
}

}  // namespace

Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> smplx_joint_rotations(
    const SmplxModel& model, const SmplxPose& pose, const SmplxPoseOptions& options) {
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> r(kSmplxJointCount, 3);
  r.row(0) = pose.global_orient.transpose();
  r.middleRows(1, 21) = pose.body;
  r.row(22) = pose.jaw.transpose();
  r.row(23) = pose.left_eye.transpose();
  r.row(24) = pose.right_eye.transpose();
  const Eigen::VectorXd left =
      full_hand(model.left_hand, pose.left_hand, pose.hands_pca, options.flat_hand_mean, "left");
  const Eigen::VectorXd right =
      full_hand(model.right_hand, pose.right_hand, pose.hands_pca, options.flat_hand_mean, "right");
  for (int j = 0; j < 15; ++j) {
    r.row(25 + j) = left.segment<3>(3 * j).transpose();
    r.row(40 + j) = right.segment<3>(3 * j).transpose();
  }
  return r;
}

SkeletonPose smplx_skeleton_pose(const SmplxModel& model, const BodyModel& shaped, const SmplxPose& pose,
                                 const SmplxPoseOptions& options) {
  if (shaped.joints.size() != static_cast<size_t>(kSmplxJointCount))
    throw std::invalid_argument("a SMPL-X pose needs a 55-joint SMPL-X body, this one has " +
                                std::to_string(shaped.joints.size()));
  const auto aa = smplx_joint_rotations(model, pose, options);
  SkeletonPose sp = SkeletonPose::rest(shaped.joints.size());
  for (int j = 0; j < kSmplxJointCount; ++j)
    sp.rotation[static_cast<size_t>(j)] = rodrigues(aa.row(j).transpose());
  sp.translation[0] =
      shaped.joints[0].rest.translation + pose.transl * (pose.frame.metres_per_unit / shaped.metres_per_unit);
  // Parameters live in the capture frame; the model wants its own up axis.
  sp.world.topLeftCorner<3, 3>() = up_axis_change(pose.frame.up, shaped.up);
  return sp;
}

PosedBody pose_smplx(const SmplxModel& model, const SmplxPose& pose, const SmplxPoseOptions& options) {
  // Coefficients beyond what the model was loaded with are dropped (AMASS carries 16 betas; load
  // the model with shape_count = 16 to use them all).
  const auto head = [](const Eigen::VectorXd& v, size_t n) {
    return Eigen::VectorXd(v.head(std::min<Eigen::Index>(v.size(), static_cast<Eigen::Index>(n))));
  };
  // A lean copy — skeleton, weights, regressor, no blend-shape bases (a real model's posedirs alone
  // are 120 MB) — shaped here, its joints regressed, the correctives added, then skinned.
  const BodyModel& full = model.body;
  BodyModel lean;
  lean.name = full.name;
  lean.source = full.source;
  lean.joints = full.joints;
  lean.weights = full.weights;
  lean.joint_regressor = full.joint_regressor;
  lean.up = full.up;
  lean.metres_per_unit = full.metres_per_unit;
  lean.model_to_scene = full.model_to_scene;
  lean.template_vertices =
      apply_blend_shapes(full.template_vertices, full.shape, head(pose.betas, full.shape.count()));
  lean.template_vertices = apply_blend_shapes(lean.template_vertices, full.expression,
                                              head(pose.expression, full.expression.count()));
  BodyModel shaped = shaped_model(lean, Eigen::VectorXd(), Eigen::VectorXd());
  const SkeletonPose sp = smplx_skeleton_pose(model, shaped, pose, options);
  if (full.pose_correctives.count() != 0)
    shaped.template_vertices = apply_blend_shapes(shaped.template_vertices, full.pose_correctives,
                                                  pose_corrective_feature(local_matrices(shaped, sp)));
  return pose_body(shaped, sp);
}

}  // namespace ctrlavatar::geometry
