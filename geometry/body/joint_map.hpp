#pragma once
// A mapping from SMPL-X joints to another rig's joints, read from JSON, for smplx_pose_to_rig().
// Accepted forms: {"smplx_to_joint": [{"smplx_name": "left_hip", "joint": "thigh_l"}, ...]} (as in
// makehuman-cc0.joints.json; null joints are skipped) or a plain object {"left_hip": "thigh_l", ...}.
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace ctrlavatar::geometry {

// (SMPL-X name, rig name) pairs; an unknown SMPL-X name or a SMPL-X joint mapped twice is a
// LoadError naming the entry.
std::vector<std::pair<std::string, std::string>> read_smplx_joint_map(const std::filesystem::path& path);

}  // namespace ctrlavatar::geometry
