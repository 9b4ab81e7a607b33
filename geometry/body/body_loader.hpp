#pragma once
// The one loader of "a body file or the built-in body", by extension, for every stage:
//   "builtin" (or empty)  the built-in body (geometry/body/builtin_body.hpp), made once per process
//   .npz                  an SMPL-X model file
//   .glb / .gltf          a skinned glTF body in its own rest pose, with its animations; with a
//                         SMPL-X → rig joint map when SMPL-X poses are to drive it, every rig name of
//                         the map checked against the rig
// and the one loader of "a pose or a motion file" (SMPL-X motion: .npy, .npz, .json — a single pose
// file is a one-frame motion — or a .bvh retargeted onto an SMPL-X skeleton).
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "geometry/body/body_model.hpp"
#include "geometry/body/gltf_animation.hpp"
#include "geometry/body/smplx_model.hpp"
#include "geometry/body/smplx_pose.hpp"

namespace ctrlavatar::geometry {

enum class BodyKind { Builtin, Smplx, Gltf };
const char* body_kind_name(BodyKind kind);  // "builtin", "smplx", "gltf": subject.json's body_model.type

struct BodyLoadOptions {
  std::string skin;                 // glTF: which skin (empty: the first)
  std::filesystem::path joint_map;  // glTF: SMPL-X → rig joint names (read_smplx_joint_map)
  bool joint_map_beside = false;    // glTF without joint_map: take BODY.joints.json beside the body, required
};

struct LoadedBody {
  BodyKind kind = BodyKind::Builtin;
  std::filesystem::path file;                                  // empty for the built-in body
  BodyModel body;                                              // as loaded (a glTF rig in its own rest)
  std::shared_ptr<const SmplxModel> smplx;                     // built-in and .npz: the SMPL-X-layout model
  std::vector<SkeletonAnimation> animations;                   // glTF: the skin's own animations
  std::filesystem::path joint_map_file;                        // glTF: the joint map used, if any
  std::vector<std::pair<std::string, std::string>> joint_map;  // (SMPL-X, rig), each rig name in `body`
  bool smplx_layout() const { return smplx != nullptr; }
};

// Throws LoadError naming the file and what is wrong (unknown type, a missing file, a joint map
// that names a joint the rig does not have) and std::invalid_argument for a request that does not
// fit the body (a joint map for an SMPL-X body).
LoadedBody load_body(const std::filesystem::path& body, const BodyLoadOptions& options = {});

// The rig names of a joint map that `body` does not have, in the map's order.
std::vector<std::string> missing_rig_joints(
    const BodyModel& body, const std::vector<std::pair<std::string, std::string>>& joint_map);

struct MotionLoadOptions {
  std::optional<UpAxis> up;               // the capture frame, where the file does not say
  std::optional<double> metres_per_unit;  // likewise (default 1)
};

// SMPL-X motion from any pose or motion file. `skeleton` is what a BVH is retargeted onto: the
// SMPL-X-layout body itself, or the built-in SMPL-X skeleton for other rigs.
SmplxMotion load_smplx_motion(const std::filesystem::path& file, const SmplxModel& skeleton,
                              const MotionLoadOptions& options = {});

}  // namespace ctrlavatar::geometry
