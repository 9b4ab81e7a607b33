// Retargeting SMPL-X poses onto a rig with other bone lengths (geometry/body/retarget.hpp,
// RigRetargetOptions) and the one posing of a rig (geometry/body/rig_posing.hpp), on a rig made
// here: the built-in SMPL-X skeleton with every bone 1.25× as long, so no data file is needed.
#include <gtest/gtest.h>

#include "geometry/body/builtin_skeleton.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/body/retarget.hpp"
#include "geometry/body/rig_posing.hpp"
#include "geometry/body/rotation.hpp"

using namespace ctrlavatar::geometry;

namespace {

constexpr double kScale = 1.25;

struct Scene {
  SmplxModel skeleton = builtin_smplx_skeleton();
  BodyModel rig;
  std::vector<std::pair<std::string, std::string>> map;  // (SMPL-X, rig): the 22 body joints, same names
  Scene() {
    rig = skeleton.body;
    rig.name = "long-boned";
    for (auto& j : rig.joints) j.rest.translation *= kScale;
    const Matrices4 rest = forward_kinematics(rig, local_matrices(rig, SkeletonPose{}));
    for (size_t j = 0; j < rig.joint_count(); ++j) rig.joints[j].inverse_bind = rest[j].inverse();
    for (size_t j = 0; j < 22; ++j) map.emplace_back(rig.joints[j].name, rig.joints[j].name);
  }
  Eigen::Vector3d rest_pelvis() const {
    return forward_kinematics(rig, local_matrices(rig, SkeletonPose{}))[0].topRightCorner<3, 1>();
  }
};

SmplxPose travelling_pose() {
  SmplxPose p;
  p.transl = Eigen::Vector3d(0.3, 0.05, -0.2);
  p.global_orient = Eigen::Vector3d(0.1, 0.6, -0.05);
  p.body.row(3) << 1.1, 0, 0;    // left knee
  p.body.row(15) << 0, 0, -0.7;  // left shoulder
  return p;
}

}  // namespace

TEST(RigRetarget, TheTranslationScaleIsTheBoneLengthRatio) {
  const Scene s;
  EXPECT_NEAR(smplx_rig_translation_scale(s.skeleton, s.rig, s.map), kScale, 1e-12);
  EXPECT_NEAR(smplx_rig_translation_scale(s.skeleton, s.skeleton.body, s.map), 1.0, 1e-12);
}

// A motion made on the SMPL-X skeleton: its transl is metres of that skeleton, so the rig's root
// travels 1.25× as far (scale_translation on, the default).
TEST(RigRetarget, AMotionFromAnotherSkeletonTravelsScaled) {
  const Scene s;
  const SmplxPose p = travelling_pose();
  const SkeletonPose sp = smplx_pose_to_rig(s.skeleton, p, s.rig, s.map, SmplxPoseOptions{true});
  const Eigen::Vector3d moved = rig_bones(s.rig, sp).joint_world[0].topRightCorner<3, 1>() - s.rest_pelvis();
  EXPECT_LT((moved - kScale * p.transl).norm(), 1e-9) << moved.transpose();
}

// A subject's own pose of the rig: transl is metres of the rig, the root moves by it exactly; the
// rotations are the same either way.
TEST(RigRetarget, ASubjectsOwnPoseTravelsAsItSays) {
  const Scene s;
  const SmplxPose p = travelling_pose();
  RigRetargetOptions own;
  own.scale_translation = false;
  const RigBones off =
      rig_bones(s.rig, smplx_pose_to_rig(s.skeleton, p, s.rig, s.map, SmplxPoseOptions{true}, own));
  const RigBones on =
      rig_bones(s.rig, smplx_pose_to_rig(s.skeleton, p, s.rig, s.map, SmplxPoseOptions{true}));
  const Eigen::Vector3d moved = off.joint_world[0].topRightCorner<3, 1>() - s.rest_pelvis();
  EXPECT_LT((moved - p.transl).norm(), 1e-9) << moved.transpose();
  double rotation = 0, offset = 0;
  for (size_t j = 0; j < on.joint_world.size(); ++j) {
    rotation = std::max(rotation,
                        (on.joint_world[j].topLeftCorner<3, 3>() - off.joint_world[j].topLeftCorner<3, 3>())
                            .cwiseAbs()
                            .maxCoeff());
    // Every joint is moved by the same difference of the root's travel.
    const Eigen::Vector3d d =
        on.joint_world[j].topRightCorner<3, 1>() - off.joint_world[j].topRightCorner<3, 1>();
    offset = std::max(offset, (d - (kScale - 1) * p.transl).norm());
  }
  EXPECT_LT(rotation, 1e-12);
  EXPECT_LT(offset, 1e-9);
  // The bones follow the pose: the left knee bends by the pose's angle on the rig too.
  const Eigen::Matrix3d knee =
      off.joint_world[1].topLeftCorner<3, 3>().transpose() * off.joint_world[4].topLeftCorner<3, 3>();
  EXPECT_NEAR(axis_angle_from_matrix(knee).norm(), 1.1, 1e-6);
}

// The one posing: pose_rig is LBS of the rig's rest template by W_j · inverse_bind_j, the world
// transform included; at rest it gives the template back.
TEST(RigPosing, PoseRigIsLbsFromTheRest) {
  BodyModel rig;
  rig.name = "two bones";
  rig.joints.resize(2);
  rig.joints[0].name = "root";
  rig.joints[1].name = "tip";
  rig.joints[1].parent = 0;
  rig.joints[1].rest.translation = Eigen::Vector3d(0, 1, 0);
  rig.joints[1].rest.rotation =
      Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()));  // a bent rest
  const Matrices4 rest = forward_kinematics(rig, local_matrices(rig, SkeletonPose{}));
  for (size_t j = 0; j < 2; ++j) rig.joints[j].inverse_bind = rest[j].inverse();
  rig.template_vertices.resize(3, 3);
  rig.template_vertices << 0.1, 0.5, 0, 0, 1.5, 0.2, -0.1, 1.0, 0.1;
  rig.weights = SkinningWeights::from_dense((Eigen::MatrixXd(3, 2) << 1, 0, 0, 1, 0.4, 0.6).finished());
  EXPECT_LT((pose_rig(rig, SkeletonPose{}).vertices - rig.template_vertices).cwiseAbs().maxCoeff(), 1e-12);
  SkeletonPose pose = SkeletonPose::rest(2);
  pose.rotation[1] = rodrigues(Eigen::Vector3d(0, 0, 0.9));
  pose.world.topRightCorner<3, 1>() = Eigen::Vector3d(2, 0, 0);
  const PosedBody posed = pose_rig(rig, pose);
  const Matrices4 w = forward_kinematics(rig, local_matrices(rig, pose));
  for (Eigen::Index v = 0; v < 3; ++v) {
    Eigen::Vector4d want = Eigen::Vector4d::Zero();
    for (size_t j = 0; j < 2; ++j)
      want += rig.weights.to_dense(2)(v, static_cast<Eigen::Index>(j)) *
              (pose.world * w[j] * rig.joints[j].inverse_bind) *
              rig.template_vertices.row(v).transpose().homogeneous();
    EXPECT_LT((posed.vertices.row(v).transpose() - want.head<3>()).norm(), 1e-12) << "vertex " << v;
  }
  EXPECT_LT((posed.joint_world[1] - pose.world * w[1]).cwiseAbs().maxCoeff(), 1e-12);
}
