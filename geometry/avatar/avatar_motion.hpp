#pragma once
// What animate and export share to drive a trained avatar by a motion:
//   condition  c = pose_condition(body pose (21 × 3 axis-angle, as make_geometry_frame), the first
//              10 expression coefficients (0 where absent)): the IDN's input, as in training;
//   bones      T_rel,j = T_j(pose) · T_j(canonical)⁻¹ (CanonicalBody::relative_bones): what LBS of
//              canonical points takes;
//   worlds     W_j(pose) = world(pose) · G_j(pose) in double, the joint world matrices (G by forward
//              kinematics of the shaped body, `world` the pose's frame change). Since
//              T_j = W_j · IB_j (IB the body's inverse bind), T_rel,j = W_j(pose) · W_j(canonical)⁻¹:
//              a glTF skin with bind pose = the canonical pose and inverse bind W_j(canonical)⁻¹
//              gives the same skinning matrices as the runtime.
// The motion: load_smplx_motion (BVH retargeted onto the avatar's body, SMPL-X .npz/.npy/.json),
// every frame given the avatar's betas (an avatar has one shape), resampled to `fps` when > 0,
// then the half-open frame range [first, last) of the resampled motion.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "geometry/avatar/avatar_folder.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/body/smplx_pose.hpp"

namespace ctrlavatar::geometry {

std::vector<float> avatar_pose_condition(const SmplxPose& pose);

Matrices4 avatar_joint_worlds(const CanonicalBody& body, const SmplxPose& pose);

struct AvatarMotionRequest {
  std::filesystem::path file;  // empty: one frame in the canonical pose
  std::optional<UpAxis> up;    // the capture frame of a file that does not say
  double fps = 0;              // resample to this rate (0: keep the file's)
  double fallback_fps = 30;    // the rate of a file that does not say
  size_t first = 0;            // frames [first, last) of the resampled motion
  std::optional<size_t> last;  // empty: to the end
  // The file holds a rig avatar's own poses (its subject's poses/fNNNN.json: `transl` in metres of
  // the rig), not a motion made on the SMPL-X skeleton: `transl` is kept as it is instead of being
  // scaled to the rig's bone lengths. No effect on SMPL-X-layout avatars (the scale is 1).
  bool own_poses = false;
};

struct AvatarMotion {
  SmplxMotion motion;            // the kept frames, at `fps`
  size_t file_frames = 0;        // as loaded
  double file_fps = 0;           // as loaded (the fallback when the file does not say)
  bool file_states_fps = false;  // whether the file gave its rate
  size_t resampled_frames = 0;   // after resampling, before the range
  size_t first = 0;              // the kept range within the resampled motion
  std::string summary;           // one line: how long the motion is and what is kept
};

// Throws LoadError naming the file for a missing/unreadable motion or an empty or out-of-range
// frame range.
AvatarMotion load_avatar_motion(const LoadedAvatar& avatar, const AvatarMotionRequest& request);

}  // namespace ctrlavatar::geometry
