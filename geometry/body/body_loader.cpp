#include "geometry/body/body_loader.hpp"

#include <stdexcept>

#include "geometry/body/builtin_body.hpp"
#include "geometry/body/bvh.hpp"
#include "geometry/body/gltf_skin.hpp"
#include "geometry/body/joint_map.hpp"
#include "geometry/body/pose_io.hpp"
#include "geometry/body/retarget.hpp"
#include "geometry/io/load_error.hpp"

namespace ctrlavatar::geometry {

const char* body_kind_name(BodyKind kind) {
  switch (kind) {
    case BodyKind::Smplx:
      return "smplx";
    case BodyKind::Gltf:
      return "gltf";
    case BodyKind::Builtin:
      break;
  }
  return "builtin";
}

std::vector<std::string> missing_rig_joints(
    const BodyModel& body, const std::vector<std::pair<std::string, std::string>>& joint_map) {
  std::vector<std::string> missing;
  for (const auto& [smplx_name, rig_name] : joint_map)
    if (body.find_joint(rig_name) < 0) missing.push_back(rig_name);
  return missing;
}

LoadedBody load_body(const std::filesystem::path& path, const BodyLoadOptions& options) {
  LoadedBody b;
  const std::string ext = path.extension().string();
  const bool builtin = path.empty() || path == "builtin";
  if ((builtin || ext == ".npz") && (!options.joint_map.empty() || !options.skin.empty()))
    throw std::invalid_argument("a joint map or a skin name is for glTF bodies; " +
                                (builtin ? std::string("the built-in body") : path.string()) +
                                " is in the SMPL-X layout already");
  if (builtin) {
    static const auto model = std::make_shared<const SmplxModel>(builtin_body());
    b.kind = BodyKind::Builtin;
    b.smplx = model;
    b.body = model->body;
    return b;
  }
  if (!std::filesystem::exists(path)) throw LoadError(path.string(), "", "the body file does not exist");
  b.file = path;
  if (ext == ".npz") {
    auto model = std::make_shared<const SmplxModel>(load_smplx(path));
    b.kind = BodyKind::Smplx;
    b.body = model->body;
    b.smplx = std::move(model);
    return b;
  }
  if (ext != ".glb" && ext != ".gltf")
    throw LoadError(path.string(), "",
                    "unknown body file type '" + ext + "' (expected .npz, .glb or .gltf, or builtin)");
  GltfLoadOptions gltf;
  gltf.skin = options.skin;
  GltfSkinnedModel g = load_gltf_skin(path, gltf);
  b.kind = BodyKind::Gltf;
  b.body = std::move(g.body);
  b.animations = std::move(g.animations);
  b.joint_map_file = options.joint_map;
  if (b.joint_map_file.empty() && options.joint_map_beside) {
    const std::filesystem::path beside = path.parent_path() / (path.stem().string() + ".joints.json");
    if (!std::filesystem::exists(beside))
      throw std::invalid_argument("a glTF body needs a SMPL-X joint map (--map), and there is no " +
                                  beside.string());
    b.joint_map_file = beside;
  }
  if (!b.joint_map_file.empty()) {
    b.joint_map = read_smplx_joint_map(b.joint_map_file);
    const auto missing = missing_rig_joints(b.body, b.joint_map);
    if (!missing.empty()) {
      std::string list;
      for (const auto& m : missing) list += (list.empty() ? "'" : ", '") + m + "'";
      throw LoadError(b.joint_map_file.string(), "",
                      "names rig joints that " + path.filename().string() + " does not have: " + list);
    }
  }
  return b;
}

SmplxMotion load_smplx_motion(const std::filesystem::path& file, const SmplxModel& skeleton,
                              const MotionLoadOptions& options) {
  if (file.extension() == ".bvh") return retarget_bvh_to_smplx(read_bvh(file), skeleton.body);
  MotionReadOptions read;
  read.up = options.up;
  read.metres_per_unit = options.metres_per_unit;
  return read_smplx_motion(file, read);
}

}  // namespace ctrlavatar::geometry
