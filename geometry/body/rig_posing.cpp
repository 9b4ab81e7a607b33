#include "geometry/body/rig_posing.hpp"

#include <stdexcept>

namespace ctrlavatar::geometry {

RigBones rig_bones(const BodyModel& rig, const SkeletonPose& pose) {
  RigBones b;
  b.joint_world = forward_kinematics(rig, local_matrices(rig, pose));
  for (auto& w : b.joint_world) w = pose.world * w;
  b.transforms = skinning_transforms(rig, b.joint_world);
  return b;
}

Vertices skin_from_rest(const Vertices& rest, const SkinningWeights& w, const Matrices4& t) {
  if (w.vertex_count() != static_cast<size_t>(rest.rows()))
    throw std::invalid_argument("skin_from_rest: one weight set per vertex needed");
  Vertices out(rest.rows(), 3);
  for (Eigen::Index v = 0; v < rest.rows(); ++v) {
    Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
    for (uint32_t e = w.offsets[static_cast<size_t>(v)]; e < w.offsets[static_cast<size_t>(v) + 1]; ++e) {
      const auto j = static_cast<size_t>(w.joints[e]);
      if (j >= t.size())
        throw std::invalid_argument("skin_from_rest: a weight names joint " + std::to_string(j) + " of " +
                                    std::to_string(t.size()));
      m += w.weights[e] * t[j];
    }
    out.row(v) = (m.topLeftCorner<3, 3>() * rest.row(v).transpose() + m.topRightCorner<3, 1>()).transpose();
  }
  return out;
}

PosedBody pose_rig(const BodyModel& rig, const SkeletonPose& pose) {
  RigBones b = rig_bones(rig, pose);
  PosedBody out;
  out.vertices = skin_from_rest(rig.template_vertices, rig.weights, b.transforms);
  out.joint_world = std::move(b.joint_world);
  return out;
}

SkeletonPose rig_pose_from_smplx(const SmplxModel& skeleton, const SmplxPose& pose, const BodyModel& rig,
                                 const std::vector<std::pair<std::string, std::string>>& joint_map,
                                 const RigRetargetOptions& retarget) {
  SmplxPoseOptions o;
  o.flat_hand_mean = true;  // the SMPL-X side has no hand PCA: hands are full axis-angle from a flat hand
  return smplx_pose_to_rig(skeleton, pose, rig, joint_map, o, retarget);
}

PosedBody pose_rig_smplx(const SmplxModel& skeleton, const SmplxPose& pose, const BodyModel& rig,
                         const std::vector<std::pair<std::string, std::string>>& joint_map,
                         const RigRetargetOptions& retarget) {
  return pose_rig(rig, rig_pose_from_smplx(skeleton, pose, rig, joint_map, retarget));
}

}  // namespace ctrlavatar::geometry
