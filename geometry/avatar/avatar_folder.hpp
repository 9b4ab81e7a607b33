#pragma once
// An avatar on disk: the folder `train-geometry` writes and every later stage (extract, eval,
// texture, animate, export) reads through load_avatar(). docs/formats.md "Avatars" has the layout:
//   avatar.json          the manifest below (format, version, the body, the canonical pose, the
//                        networks, the preset and its hash, the training record)
//   models/              a copy of the body file (SMPL-X .npz; none for the built-in body), so the
//                        avatar stands alone
//   checkpoints/         step-NNNNNNN.ckpt (nn/checkpoint.hpp: parameters + Adam state), the last
//                        good one named in avatar.json
//   loss.jsonl, loss.png, train.log   the training record as data, plot and text
//   canonical.ply        the canonical mesh (x_o space: pose-free), when extracted
// Every file is written to a temporary name and renamed: a crash leaves the last good state.
#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "geometry/avatar/avatar_model.hpp"
#include "geometry/avatar/geometry_preset.hpp"
#include "geometry/avatar/training_data.hpp"
#include "geometry/mesh/triangle_mesh.hpp"

namespace ctrlavatar::geometry {

constexpr const char* kAvatarManifest = "avatar.json";
constexpr const char* kAvatarFormat = "ctrlavatar-avatar";
constexpr int kAvatarFormatVersion = 1;

struct AvatarTrainingRecord {
  size_t steps_done = 0, steps = 0;
  size_t points_seen = 0;  // occupancy points through Broyden, over all steps
  double seconds = 0;      // training time over all runs (resumes add up)
  std::uint64_t seed = 42;
  std::string device, cpu;          // the OpenCL device and the host CPU model of the last run
  std::string checkpoint;           // the last good checkpoint, relative to the folder
  std::vector<std::string> frames;  // the training frames, in the order steps take them
  bool complete() const { return steps_done >= steps && steps > 0; }
};

struct AvatarManifest {
  int version = kAvatarFormatVersion;
  std::string name;                   // the subject folder's name
  std::string subject;                // the subject it was trained from (as given; informational)
  std::string body_type = "builtin";  // "builtin", "smplx" or "gltf"
  std::string body_path;              // smplx, gltf: the copy under models/, relative to the folder
  std::string body_joint_map;         // gltf: the copy of its SMPL-X joint map, relative to the folder
  std::vector<double> betas;
  bool flat_hand_mean = true;
  std::vector<std::string> joint_names;
  std::vector<int> parents;
  std::vector<float> canonical_axis_angles;  // J x 3: the canonical pose
  bool idn = true;
  GeometryPreset preset;
  std::string preset_hash;
  std::array<float, 3> box_lower{}, box_upper{};  // the extraction box (canonical space)
  AvatarTrainingRecord training;
  std::string canonical_mesh;                         // "canonical.ply" once extracted
  nlohmann::json results = nlohmann::json::object();  // measured numbers (accuracy, extraction)
  nlohmann::json to_json() const;
  static AvatarManifest from_json(const nlohmann::json& j, const std::string& file);
};

AvatarManifest read_avatar_manifest(const std::filesystem::path& folder);
void write_avatar_manifest(const std::filesystem::path& folder, const AvatarManifest& manifest);

// The JSON a checkpoint's config must match: the four networks and whether the IDN is on.
nlohmann::json avatar_checkpoint_config(const AvatarConfig& config);

// A trained avatar, ready to evaluate: the body in its canonical pose, the model with the
// parameters of the manifest's checkpoint, and the canonical mesh when there is one.
struct LoadedAvatar {
  std::filesystem::path folder;
  AvatarManifest manifest;
  CanonicalBody body;
  AvatarConfig config;
  std::unique_ptr<AvatarModel> model;
  TriangleMesh canonical;  // empty until extracted
  bool has_mesh() const { return canonical.vertex_count() > 0; }
};

// Throws LoadError naming the file (a missing or bad manifest, a missing checkpoint or body copy,
// a checkpoint that does not match the networks) — `require_mesh`: also a missing canonical.ply.
LoadedAvatar load_avatar(ocl::Context& ctx, const std::filesystem::path& folder, bool require_mesh = false);

}  // namespace ctrlavatar::geometry
