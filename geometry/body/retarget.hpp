#pragma once
// Retargeting a posed source skeleton onto a target rig by matching bone directions.
//
// Per mapped target joint j (parents first), its world rotation change from rest Δ_j starts from
// the source joint's own change Δ_s times a rest-orientation correction C_j (the rotation that
// takes j's rest child-bone directions onto the source's rest directions: the A-pose vs T-pose
// fix at the shoulders), then is refined so the posed child bones point exactly where the
// source's do (one child: the smallest such rotation keeps the source's twist; several children:
// the best rotation in the least-squares sense). Unmapped joints follow their parent. The root
// moves with the source root, scaled by the ratio of mapped bone lengths: with contact joints its
// height is measured from each skeleton's floor, without them it moves by the source's
// displacement from rest.
//
// That scaling is right for a motion from another skeleton (a BVH, an SMPL-X motion driving a
// glTF rig: its translations are metres of the source) and wrong for a subject's own poses on its
// rig (poses/fNNNN.json of a glTF subject: its `transl` is metres of that rig), which move the root
// by the source's displacement unscaled: RigRetargetOptions::scale_translation says which.
#include <string>
#include <utility>
#include <vector>

#include "geometry/body/body_model.hpp"
#include "geometry/body/bvh.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/body/smplx_model.hpp"
#include "geometry/body/smplx_pose.hpp"

namespace ctrlavatar::geometry {

// A source skeleton in the target's frame and units (metres, same up axis).
struct SourceSkeleton {
  std::vector<std::string> names;
  std::vector<int> parents;
  Matrices4 rest_world;
};

struct RigRetargetOptions {
  // true: the root's travel is scaled by the ratio of bone lengths (a motion from another skeleton);
  // false: moved by the source's displacement as it is (a subject's own poses, metres of the rig).
  bool scale_translation = true;
};

class SkeletonRetargeter {
 public:
  // `pairs`: (target joint name, source joint name). Names missing on either side are errors.
  // `contact_joints`: target joints that touch the floor (feet); empty: no floor alignment.
  SkeletonRetargeter(const BodyModel& target, const SourceSkeleton& source,
                     const std::vector<std::pair<std::string, std::string>>& pairs,
                     const std::vector<std::string>& contact_joints = {});
  // source_floor: the floor height in the source (target frame, metres).
  void set_source_floor(double height) { source_floor_ = height; }
  // The target pose matching one posed source frame (world matrices of the source joints).
  SkeletonPose retarget(const Matrices4& source_world) const;
  double scale() const { return scale_; }  // target / source bone length
  int source_of(size_t target_joint) const { return map_[target_joint]; }
  const Matrices4& target_rest_world() const { return target_rest_; }
  // false: the root follows the source's displacement unscaled (RigRetargetOptions).
  void set_scale_translation(bool on) { scale_translation_ = on; }

 private:
  const BodyModel& target_;
  SourceSkeleton source_;
  std::vector<int> map_;    // target joint → source joint or -1
  std::vector<int> order_;  // target parents first
  std::vector<std::vector<int>> mapped_children_;
  std::vector<Eigen::Matrix3d, Eigen::aligned_allocator<Eigen::Matrix3d>> correction_;
  Matrices4 target_rest_;
  double scale_ = 1.0;
  double source_floor_ = 0.0;
  double target_floor_ = 0.0;
  bool has_floor_ = false;
  std::vector<int> contacts_;  // target contact joints
  int up_axis_ = 1;
  bool scale_translation_ = true;
};

// CMU (cgspeed BVH) joint names for the SMPL-X body joints: (SMPL-X name, BVH name).
const std::vector<std::pair<std::string, std::string>>& smplx_from_cmu_bvh();

struct BvhRetargetOptions {
  double metres_per_unit = 0.0254 / 0.45;  // CMU's units (1/0.45 inch)
  UpAxis bvh_up = UpAxis::Y;
  double fps = 0.0;  // resample to this rate; 0 keeps the file's
  std::vector<std::pair<std::string, std::string>> joint_map = smplx_from_cmu_bvh();
};

// BVH motion as SMPL-X poses for `smplx_body` (55 SMPL-X joints, any rest pose; its rest joint
// positions are used), in the body's frame. Hands, jaw and eyes stay at rest (pose them with
// flat_hand_mean). The first frame's floor is the lowest foot position over the clip.
SmplxMotion retarget_bvh_to_smplx(const BvhMotion& bvh, const BodyModel& smplx_body,
                                  const BvhRetargetOptions& options = {});

// Resamples motion to `fps` (rotations by slerp, translations linearly), first frame kept.
SmplxMotion resample(const SmplxMotion& motion, double fps);

// SMPL-X poses driving another rig through a (SMPL-X name, rig name) mapping such as the
// smplx_to_joint table of makehuman-cc0.joints.json, with the rest-orientation correction.
// `retarget.scale_translation`: on for a motion made on `smplx` (or another skeleton), off for a
// subject's own poses of `rig` (geometry/body/rig_posing.hpp).
SkeletonPose smplx_pose_to_rig(const SmplxModel& smplx, const SmplxPose& pose, const BodyModel& rig,
                               const std::vector<std::pair<std::string, std::string>>& rig_from_smplx,
                               const SmplxPoseOptions& options = {}, const RigRetargetOptions& retarget = {});

// The ratio of mapped bone lengths rig / SMPL-X skeleton at rest (zero betas) that
// smplx_pose_to_rig scales translations by (MakeHuman vs the built-in skeleton: 1.0107).
double smplx_rig_translation_scale(const SmplxModel& smplx, const BodyModel& rig,
                                   const std::vector<std::pair<std::string, std::string>>& rig_from_smplx);

}  // namespace ctrlavatar::geometry
