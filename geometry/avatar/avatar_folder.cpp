#include "geometry/avatar/avatar_folder.hpp"

#include <cmath>
#include <fstream>

#include "geometry/avatar/body_hands.hpp"
#include "geometry/io/json_text.hpp"
#include "geometry/io/load_error.hpp"
#include "geometry/io/ply_io.hpp"
#include "host/base/atomic_file.hpp"
#include "nn/checkpoint.hpp"

namespace ctrlavatar::geometry {
namespace fs = std::filesystem;
using nlohmann::json;

json AvatarManifest::to_json() const {
  json body = {{"type", body_type}, {"betas", betas}, {"flat_hand_mean", flat_hand_mean}};
  if (!body_path.empty()) body["path"] = body_path;
  if (!body_joint_map.empty()) body["joint_map"] = body_joint_map;
  return {{"format", kAvatarFormat},
          {"version", version},
          {"name", name},
          {"subject", subject},
          {"body", body},
          {"skeleton", {{"joints", joint_names}, {"parents", parents}}},
          {"canonical_pose",
           {{"kind", "smplx-da: hips ±30° about z, jaw 0.2 rad"}, {"axis_angles", canonical_axis_angles}}},
          {"idn", idn},
          {"preset", preset.to_json()},
          {"preset_hash", preset_hash},
          {"box", {box_lower, box_upper}},
          {"training",
           {{"steps_done", training.steps_done},
            {"steps", training.steps},
            {"points_seen", training.points_seen},
            {"seconds", training.seconds},
            {"seed", training.seed},
            {"device", training.device},
            {"cpu", training.cpu},
            {"checkpoint", training.checkpoint},
            {"frames", training.frames},
            {"complete", training.complete()}}},
          {"canonical_mesh", canonical_mesh},
          {"results", results}};
}

AvatarManifest AvatarManifest::from_json(const json& j, const std::string& file) {
  AvatarManifest m;
  auto need = [&](const json& o, const char* key, const std::string& where) -> const json& {
    if (!o.is_object() || !o.contains(key))
      throw LoadError(file, where.empty() ? key : where + "." + key, "missing");
    return o.at(key);
  };
  try {
    if (need(j, "format", "") != kAvatarFormat)
      throw LoadError(file, "format", std::string("must be \"") + kAvatarFormat + "\"");
    m.version = need(j, "version", "").get<int>();
    if (m.version != kAvatarFormatVersion)
      throw LoadError(file, "version",
                      std::to_string(m.version) + " is not supported (this program reads version " +
                          std::to_string(kAvatarFormatVersion) + ")");
    m.name = need(j, "name", "").get<std::string>();
    m.subject = need(j, "subject", "").get<std::string>();
    const json& body = need(j, "body", "");
    m.body_type = need(body, "type", "body").get<std::string>();
    if (m.body_type != "builtin" && m.body_type != "smplx" && m.body_type != "gltf")
      throw LoadError(file, "body.type", "must be \"builtin\", \"smplx\" or \"gltf\"");
    if (m.body_type != "builtin") m.body_path = need(body, "path", "body").get<std::string>();
    if (m.body_type == "gltf") m.body_joint_map = need(body, "joint_map", "body").get<std::string>();
    m.betas = need(body, "betas", "body").get<std::vector<double>>();
    m.flat_hand_mean = need(body, "flat_hand_mean", "body").get<bool>();
    const json& skel = need(j, "skeleton", "");
    m.joint_names = need(skel, "joints", "skeleton").get<std::vector<std::string>>();
    m.parents = need(skel, "parents", "skeleton").get<std::vector<int>>();
    if (m.parents.size() != m.joint_names.size())
      throw LoadError(file, "skeleton.parents", "not one per joint");
    m.canonical_axis_angles =
        need(need(j, "canonical_pose", ""), "axis_angles", "canonical_pose").get<std::vector<float>>();
    if (m.canonical_axis_angles.size() != 3 * m.joint_names.size())
      throw LoadError(file, "canonical_pose.axis_angles", "must hold 3 values per joint");
    m.idn = need(j, "idn", "").get<bool>();
    m.preset = GeometryPreset::from_json(need(j, "preset", ""), file + " (preset)");
    m.preset_hash = need(j, "preset_hash", "").get<std::string>();
    if (m.preset_hash != m.preset.hash())
      throw LoadError(file, "preset_hash", "does not match the preset it describes (edited by hand?)");
    const auto box = need(j, "box", "").get<std::vector<std::array<float, 3>>>();
    if (box.size() != 2) throw LoadError(file, "box", "must be [[x0, y0, z0], [x1, y1, z1]]");
    m.box_lower = box[0];
    m.box_upper = box[1];
    for (int a = 0; a < 3; ++a)
      if (!(m.box_lower[size_t(a)] < m.box_upper[size_t(a)]))
        throw LoadError(file, "box", "each lower corner must be below the upper");
    const json& t = need(j, "training", "");
    // Counts are unsigned integers (a float such as 1e30 would not convert to size_t sensibly).
    auto count = [&](const char* key) {
      const json& v = need(t, key, "training");
      if (!v.is_number_unsigned())
        throw LoadError(file, std::string("training.") + key, "must be a non-negative integer");
      return v.get<size_t>();
    };
    m.training.steps_done = count("steps_done");
    m.training.steps = count("steps");
    m.training.points_seen = count("points_seen");
    m.training.seconds = need(t, "seconds", "training").get<double>();
    m.training.seed = need(t, "seed", "training").get<std::uint64_t>();
    m.training.device = need(t, "device", "training").get<std::string>();
    m.training.cpu = need(t, "cpu", "training").get<std::string>();
    m.training.checkpoint = need(t, "checkpoint", "training").get<std::string>();
    m.training.frames = need(t, "frames", "training").get<std::vector<std::string>>();
    m.canonical_mesh = need(j, "canonical_mesh", "").get<std::string>();
    if (j.contains("results")) m.results = j.at("results");
  } catch (const LoadError&) {
    throw;
  } catch (const std::exception& e) {
    throw LoadError(file, "file", e.what());
  }
  return m;
}

AvatarManifest read_avatar_manifest(const fs::path& folder) {
  const fs::path file = folder / kAvatarManifest;
  std::ifstream in(file, std::ios::binary);
  if (!in) throw LoadError(file.string(), "file", "cannot be opened (not an avatar folder?)");
  json j;
  try {
    j = json::parse(read_json_text(in, file.string()));
  } catch (const json::parse_error& e) {
    throw LoadError(file.string(), "file", std::string("not valid JSON: ") + e.what());
  }
  return AvatarManifest::from_json(j, file.string());
}

void write_avatar_manifest(const fs::path& folder, const AvatarManifest& manifest) {
  write_file_atomically(folder / kAvatarManifest, manifest.to_json().dump(2) + "\n");
}

json avatar_checkpoint_config(const AvatarConfig& c) {
  json j = {{"skinning", c.skinning.to_json()},
            {"occupancy", c.occupancy.to_json()},
            {"idn", c.idn},
            {"delta_scale", c.delta_scale},
            {"fusion_frequencies", c.fusion_frequencies}};
  if (c.idn) {
    j["f_cond"] = c.f_cond.to_json();
    j["f_delta"] = c.f_delta.to_json();
  }
  return j;
}

LoadedAvatar load_avatar(ocl::Context& ctx, const fs::path& folder, bool require_mesh) {
  LoadedAvatar a;
  a.folder = folder;
  a.manifest = read_avatar_manifest(folder);
  const std::string file = (folder / kAvatarManifest).string();
  const AvatarManifest& m = a.manifest;
  const fs::path body_file = m.body_type == "builtin" ? fs::path("builtin") : folder / m.body_path;
  if (m.body_type != "builtin" && !fs::exists(body_file))
    throw LoadError(file, "body.path", "'" + m.body_path + "' does not exist");
  BodyLoadOptions load;
  if (m.body_type == "gltf") {
    load.joint_map = folder / m.body_joint_map;
    if (!fs::exists(load.joint_map))
      throw LoadError(file, "body.joint_map", "'" + m.body_joint_map + "' does not exist");
  }
  a.body = make_canonical_body(load_body(body_file, load), m.betas, m.flat_hand_mean, file + ": body");
  if (a.body.joint_count() != m.joint_names.size())
    throw LoadError(file, "skeleton",
                    std::to_string(m.joint_names.size()) + " joints, the body has " +
                        std::to_string(a.body.joint_count()));
  for (size_t j = 0; j < m.joint_names.size(); ++j)
    if (a.body.shaped.joints[j].name != m.joint_names[j] || a.body.shaped.joints[j].parent != m.parents[j])
      throw LoadError(file, "skeleton.joints[" + std::to_string(j) + "]",
                      "'" + m.joint_names[j] + "' differs from the body's joint");
  try {
    a.config = m.preset.avatar_config(a.body.tree(), m.idn);
  } catch (const std::invalid_argument& e) {
    throw LoadError(file, "preset.networks", e.what());
  }
  a.model = std::make_unique<AvatarModel>(ctx, a.config, a.body.tree());
  if (m.idn && m.preset.extraction.hands == "body") {
    // The canonical mesh's hands are the body's, delta-free: posing leaves them to LBS alone.
    const auto hands = body_hand_regions(a.body);
    a.model->set_delta_mask([hands](const float* x) {
      const Eigen::Vector3d p(x[0], x[1], x[2]);
      return float(1.0 - hands_blend(hands, p));
    });
  }
  if (m.training.checkpoint.empty())
    throw LoadError(file, "training.checkpoint", "the avatar has no checkpoint yet (train it first)");
  const fs::path ckpt = folder / m.training.checkpoint;
  if (!fs::exists(ckpt))
    throw LoadError(file, "training.checkpoint", "'" + m.training.checkpoint + "' does not exist");
  nn::Adam adam(ctx, a.model->store());
  nn::load_checkpoint(ctx, ckpt, a.model->store(), adam, avatar_checkpoint_config(a.config));
  if (!m.canonical_mesh.empty() && fs::exists(folder / m.canonical_mesh))
    a.canonical = read_ply(folder / m.canonical_mesh);
  if (require_mesh && !a.has_mesh())
    throw LoadError(file, "canonical_mesh",
                    "the avatar has no canonical mesh (train-geometry extracts it at the end)");
  return a;
}

}  // namespace ctrlavatar::geometry
