#pragma once
// The one posing of a rig, for every stage (view, synth, the library): LBS from the rig's own
// rest with the composed bone transforms,
//   W_j = pose.world · FK_j(rest ⊕ pose)      (forward kinematics, body_model.hpp)
//   T_j = W_j · inverse_bind_j                 (identity at the rig's rest)
//   x   = Σ_j w_j(x) T_j [x_rest; 1]           (x_rest: the rig's rest, or a surface anchored to it)
// A mesh of the rig in another pose (SMPL-X's zero pose, the ground truth of `synth`) is this same
// posing of the rest mesh, never a copy of the rig re-rested there: skinning a re-rested template
// again blends the weights twice (for MakeHuman up to 11–25 mm off at the shoulders and elbows).
//
// SMPL-X poses drive a rig that is not SMPL-X-layout (a skinned glTF body) through a joint map and
// an SMPL-X skeleton (the built-in one; geometry/body/retarget.hpp, smplx_pose_to_rig), hands as
// full axis-angle from a flat hand (that skeleton has no hand PCA).
#include <string>
#include <utility>
#include <vector>

#include "geometry/body/body_model.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/body/retarget.hpp"
#include "geometry/body/smplx_model.hpp"
#include "geometry/body/smplx_pose.hpp"

namespace ctrlavatar::geometry {

struct RigBones {
  Matrices4 joint_world;  // W_j, pose.world included
  Matrices4 transforms;   // T_j = W_j · inverse_bind_j
};

// The composed bone transforms of a pose of `rig`.
RigBones rig_bones(const BodyModel& rig, const SkeletonPose& pose);

// x = Σ_j w_j T_j [rest; 1] for any vertices with their own weights (one row of weights per vertex).
Vertices skin_from_rest(const Vertices& rest, const SkinningWeights& weights, const Matrices4& transforms);

// The rig's template posed from its rest (no pose correctives: a glTF rig has none).
PosedBody pose_rig(const BodyModel& rig, const SkeletonPose& pose);

// The rig's pose for an SMPL-X pose, retargeted from `skeleton` (SMPL-X layout) through `joint_map`
// ((SMPL-X name, rig name) pairs). `retarget.scale_translation`: see RigRetargetOptions.
SkeletonPose rig_pose_from_smplx(const SmplxModel& skeleton, const SmplxPose& pose, const BodyModel& rig,
                                 const std::vector<std::pair<std::string, std::string>>& joint_map,
                                 const RigRetargetOptions& retarget);

// pose_rig(rig, rig_pose_from_smplx(...)): what `view` draws and `synth` poses for an SMPL-X pose.
PosedBody pose_rig_smplx(const SmplxModel& skeleton, const SmplxPose& pose, const BodyModel& rig,
                         const std::vector<std::pair<std::string, std::string>>& joint_map,
                         const RigRetargetOptions& retarget);

}  // namespace ctrlavatar::geometry
