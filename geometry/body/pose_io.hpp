#pragma once
// Reading poses and motion from files, with the capture frame always explicit.
//
// SMPL-X motion (read_smplx_motion), by extension:
//  .npy  — (N, 165) or (165,) full poses in the SMPL-X layout (see SmplxPose::from_full_pose),
//          e.g. ../shared/data/poses/example_smplx_poses.npy. The file says nothing about its
//          frame, so MotionReadOptions::up must be given.
//  .npz  — AMASS-style: poses (N, 165) SMPL-X or (N, 156) SMPL-H (no jaw/eyes), trans (N, 3),
//          betas, mocap_framerate / mocap_frame_rate; AMASS is Z-up. Or SMPL-X fit parameters:
//          global_orient, body_pose, jaw_pose, leye_pose, reye_pose, left/right_hand_pose (45 values
//          or PCA coefficients), expression, betas, transl — each (N, k), (1, k) or (k,).
//  .json — {"poses": [[165 values], ...] or [165 values], optional "layout": {"body_pose": [3, 66],
//          ...}, "transl", "betas", "expression", "fps", "up": "Y"|"Z", "metres_per_unit"}, or
//          {"frames": [{"global_orient": [...], "body_pose": [...], ...}], ...}.
// A frame stated by the file and a different one in the options is an error, not a silent pick.
#include <filesystem>
#include <map>
#include <optional>
#include <string>

#include "geometry/body/kinematics.hpp"
#include "geometry/body/smplx_pose.hpp"

namespace ctrlavatar::geometry {

struct MotionReadOptions {
  std::optional<UpAxis> up;               // the capture frame, where the file does not say
  std::optional<double> metres_per_unit;  // likewise (default 1)
};

SmplxMotion read_smplx_motion(const std::filesystem::path& path, const MotionReadOptions& options = {});

// A pose for any rig, by joint name: each joint's local rotation (replacing the rest rotation)
// and optionally translation, plus the frame the root values are in.
struct NamedJointPose {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  std::optional<Eigen::Vector3d> translation;
};
struct GenericPose {
  PoseFrame frame;
  std::map<std::string, NamedJointPose> joints;
};
// JSON: {"up": "Y", "metres_per_unit": 1, "joints": {"NAME": {"rotation": [x, y, z, w] |
// "axis_angle": [3], "translation": [3]}}}; "up" is required.
GenericPose read_generic_pose_json(const std::filesystem::path& path);
// Resolves names against the model (an unknown name is a LoadError naming it); world = the
// frame change from the pose's up axis to the model's; translations scaled to model units.
SkeletonPose to_skeleton_pose(const GenericPose& pose, const BodyModel& model,
                              const std::string& source = {});

}  // namespace ctrlavatar::geometry
