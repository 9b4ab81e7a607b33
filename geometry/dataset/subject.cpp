#include "geometry/dataset/subject.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "geometry/body/body_loader.hpp"
#include "geometry/body/joint_map.hpp"
#include "geometry/io/gltf_scan_io.hpp"
#include "geometry/body/gltf_skin.hpp"
#include "geometry/body/smplx_model.hpp"
#include "geometry/body/smplx_pose_schema.hpp"
#include "geometry/io/load_error.hpp"
#include "geometry/io/npz.hpp"
#include "geometry/io/obj_io.hpp"
#include "geometry/body/pose_io.hpp"
#include "geometry/io/ply_io.hpp"
#include "host/base/atomic_file.hpp"
#include "geometry/io/json_text.hpp"

namespace ctrlavatar {
namespace fs = std::filesystem;
using geometry::LoadError;
using json = nlohmann::json;

namespace {

json read_json(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw LoadError(path.string(), "", "cannot open the file");
  try {
    return json::parse(geometry::read_json_text(in, path.string()));
  } catch (const json::exception& e) {  // parse_error, and out_of_range for overflowing numbers
    throw LoadError(path.string(), "", std::string("not valid JSON: ") + e.what());
  }
}

std::string get_string(const json& j, const char* key, const std::string& file, const std::string& fallback) {
  if (!j.contains(key)) return fallback;
  if (!j[key].is_string()) throw LoadError(file, key, "must be a string");
  return j[key].get<std::string>();
}

std::vector<std::string> get_names(const json& j, const char* key, const std::string& file) {
  std::vector<std::string> out;
  if (!j.contains(key)) return out;
  if (!j[key].is_array())
    throw LoadError(file, std::string("split.") + key, "must be an array of frame names");
  for (const auto& v : j[key]) {
    if (!v.is_string()) throw LoadError(file, std::string("split.") + key, "must be an array of frame names");
    out.push_back(v.get<std::string>());
  }
  return out;
}

// A LoadError as a problem: its what() is "file: field: problem"; keep the three apart.
SubjectProblem from_load_error(const LoadError& e) {
  std::string message = e.what();
  const size_t prefix = e.file().size() + 2 + (e.field().empty() ? 0 : e.field().size() + 2);
  if (message.size() > prefix) message = message.substr(prefix);
  return {e.file(), e.field(), message};
}

}  // namespace

std::string SubjectProblem::text() const {
  return (warning ? "warning: " : "error: ") + file + (element.empty() ? "" : ": " + element) + ": " +
         message;
}

Subject read_subject(const fs::path& folder) {
  const auto path = folder / kSubjectManifest;
  const std::string file = path.string();
  if (!fs::is_directory(folder)) throw LoadError(folder.string(), "", "is not a folder");
  const json j = read_json(path);
  if (!j.is_object()) throw LoadError(file, "", "the manifest must be a JSON object");
  Subject s;
  if (get_string(j, "format", file, "") != "ctrlavatar-subject")
    throw LoadError(file, "format", "must be \"ctrlavatar-subject\"");
  if (!j.contains("version") || !j["version"].is_number_integer())
    throw LoadError(file, "version", "must be an integer");
  s.version = j["version"].get<int>();
  if (s.version < 1 || s.version > kSubjectFormatVersion)
    throw LoadError(file, "version",
                    std::to_string(s.version) + " is not supported (this build reads up to " +
                        std::to_string(kSubjectFormatVersion) + ")");
  s.units = get_string(j, "units", file, "metres");
  if (s.units != "metres") throw LoadError(file, "units", "'" + s.units + "' is not supported (use metres)");
  s.up_axis = get_string(j, "up_axis", file, "y");
  if (s.up_axis != "y" && s.up_axis != "z") throw LoadError(file, "up_axis", "must be \"y\" or \"z\"");

  if (j.contains("body_model")) {
    const auto& b = j["body_model"];
    if (!b.is_object()) throw LoadError(file, "body_model", "must be an object");
    s.body.type = get_string(b, "type", file, "builtin");
    s.body.path = get_string(b, "path", file, "");
    s.body.gender = get_string(b, "gender", file, "");
    s.body.skin = get_string(b, "skin", file, "");
    s.body.joint_map = get_string(b, "joint_map", file, "");
    if (s.body.type != "builtin" && s.body.type != "smplx" && s.body.type != "gltf")
      throw LoadError(file, "body_model.type", "'" + s.body.type + "' is not one of builtin, smplx, gltf");
    if (s.body.type != "builtin" && s.body.path.empty())
      throw LoadError(file, "body_model.path", "a " + s.body.type + " body model needs a path");
    if (s.body.type != "gltf" && !s.body.joint_map.empty())
      throw LoadError(file, "body_model.joint_map", "only a gltf body model takes a joint map");
    if (b.contains("hands")) {
      const auto& h = b["hands"];
      if (!h.is_object() || !h.contains("flat_hand_mean") || !h["flat_hand_mean"].is_boolean())
        throw LoadError(file, "body_model.hands",
                        "must be an object with a boolean \"flat_hand_mean\" (and \"pca_components\")");
      geometry::HandConvention c;
      c.flat_hand_mean = h["flat_hand_mean"].get<bool>();
      if (h.contains("pca_components")) {
        if (!h["pca_components"].is_number_integer() || h["pca_components"].get<long long>() < 0 ||
            h["pca_components"].get<long long>() > 45)
          throw LoadError(file, "body_model.hands.pca_components",
                          "must be an integer from 0 (axis-angle) to 45");
        c.pca_components = h["pca_components"].get<int>();
      }
      for (const auto& item : h.items())
        if (item.key() != "flat_hand_mean" && item.key() != "pca_components")
          throw LoadError(file, "body_model.hands." + item.key(),
                          "unknown key (expected flat_hand_mean, pca_components)");
      s.body.hands = c;
    }
    if (s.body.type == "smplx" && !s.body.gender.empty() && s.body.gender != "neutral" &&
        s.body.gender != "male" && s.body.gender != "female")
      throw LoadError(file, "body_model.gender", "must be neutral, male or female");
  }
  if (j.contains("betas")) {
    if (!j["betas"].is_array()) throw LoadError(file, "betas", "must be an array of numbers");
    for (size_t i = 0; i < j["betas"].size(); ++i) {
      const auto& v = j["betas"][i];
      if (!v.is_number() || !std::isfinite(v.get<double>()))
        throw LoadError(file, "betas[" + std::to_string(i) + "]", "must be a finite number");
      s.betas.push_back(v.get<double>());
    }
  }
  if (!j.contains("frames") || !j["frames"].is_array() || j["frames"].empty())
    throw LoadError(file, "frames", "must be a non-empty array");
  for (size_t i = 0; i < j["frames"].size(); ++i) {
    const auto& f = j["frames"][i];
    const std::string where = "frames[" + std::to_string(i) + "]";
    if (!f.is_object()) throw LoadError(file, where, "must be an object with name, scan and pose");
    SubjectFrame fr;
    fr.name = get_string(f, "name", file, "");
    fr.scan = get_string(f, "scan", file, "");
    fr.pose = get_string(f, "pose", file, "");
    if (fr.name.empty() || fr.scan.empty() || fr.pose.empty())
      throw LoadError(file, where, "needs non-empty \"name\", \"scan\" and \"pose\"");
    s.frames.push_back(std::move(fr));
  }
  if (j.contains("split")) {
    if (!j["split"].is_object()) throw LoadError(file, "split", "must be an object with train and test");
    s.train = get_names(j["split"], "train", file);
    s.test = get_names(j["split"], "test", file);
  }
  return s;
}

void write_subject(const fs::path& folder, const Subject& s) {
  json j;
  j["format"] = "ctrlavatar-subject";
  j["version"] = s.version;
  j["units"] = s.units;
  j["up_axis"] = s.up_axis;
  j["body_model"] = {{"type", s.body.type}};
  if (!s.body.path.empty()) j["body_model"]["path"] = s.body.path;
  if (!s.body.gender.empty()) j["body_model"]["gender"] = s.body.gender;
  if (!s.body.skin.empty()) j["body_model"]["skin"] = s.body.skin;
  if (!s.body.joint_map.empty()) j["body_model"]["joint_map"] = s.body.joint_map;
  if (s.body.hands)
    j["body_model"]["hands"] = {{"flat_hand_mean", s.body.hands->flat_hand_mean},
                                {"pca_components", s.body.hands->pca_components}};
  j["betas"] = s.betas;
  j["frames"] = json::array();
  for (const auto& f : s.frames)
    j["frames"].push_back({{"name", f.name}, {"scan", f.scan}, {"pose", f.pose}});
  j["split"] = {{"train", s.train}, {"test", s.test}};
  write_file_atomically(folder / kSubjectManifest, j.dump(2) + "\n");
}

namespace {

// Checks the values found in a pose file against the one SMPL-X pose schema
// (geometry/body/smplx_pose_schema.hpp, as the reader applies it, with a subject's required
// parameters); appends to `out`.
void check_pose_values(const std::map<std::string, std::vector<double>>& values,
                       const std::set<std::string>& unreadable, const std::string& file,
                       const std::optional<geometry::HandConvention>& hands,
                       std::vector<SubjectProblem>& out) {
  std::map<std::string, size_t> widths;
  for (const auto& [key, v] : values) widths[key] = v.size();
  for (const auto& p : geometry::check_smplx_parameters(widths, geometry::PoseUse::SubjectFrame,
                                                        {unreadable.begin(), unreadable.end()}))
    out.push_back({file, p.field, p.message});
  if (hands)
    for (const auto& p : geometry::check_hand_convention(widths, *hands))
      out.push_back({file, p.field, p.message});
  for (const auto& [key, v] : values)
    for (size_t i = 0; i < v.size(); ++i)
      if (!std::isfinite(v[i])) {
        out.push_back({file, key + "[" + std::to_string(i) + "]", "is not finite"});
        break;
      }
}

}  // namespace

std::vector<SubjectProblem> check_pose_json(const std::string& text, const std::string& file,
                                            const std::optional<geometry::HandConvention>& hands) {
  std::vector<SubjectProblem> out;
  json j;
  try {
    geometry::check_json_nesting(text, file);
    j = json::parse(text);
  } catch (const LoadError& e) {
    out.push_back(from_load_error(e));
    return out;
  } catch (const json::exception& e) {  // parse_error, and out_of_range for overflowing numbers
    out.push_back({file, "", std::string("not valid JSON: ") + e.what()});
    return out;
  }
  if (!j.is_object()) {
    out.push_back({file, "", "a pose must be a JSON object of SMPL-X parameters"});
    return out;
  }
  std::map<std::string, std::vector<double>> values;
  std::set<std::string> unreadable;
  for (const auto& [key, v] : j.items()) {
    if (geometry::is_pose_metadata_key(key)) continue;
    std::vector<double> flat;
    if (!geometry::flatten_pose_values(v, flat)) {
      out.push_back({file, key, "must be a list of numbers (or of lists of numbers)"});
      unreadable.insert(key);
      continue;
    }
    values[key] = std::move(flat);
  }
  check_pose_values(values, unreadable, file, hands, out);
  return out;
}

std::vector<SubjectProblem> check_pose_file(const fs::path& path,
                                            const std::optional<geometry::HandConvention>& hands) {
  const std::string file = path.string();
  const auto ext = path.extension().string();
  if (!fs::exists(path)) return {{file, "", "the pose file does not exist"}};
  if (ext == ".json") {
    std::ifstream in(path, std::ios::binary);
    if (!in) return {{file, "", "cannot open the file"}};
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    try {
      geometry::check_json_nesting(text, file);
    } catch (const LoadError& e) {
      return {from_load_error(e)};
    }
    // The generic per-joint form (rigs other than SMPL-X) has a "joints" object.
    if (text.find("\"joints\"") != std::string::npos) {
      try {
        const auto j = json::parse(text);
        if (j.is_object() && j.contains("joints") && !j.contains("body_pose")) {
          geometry::read_generic_pose_json(path);
          return {};
        }
      } catch (const LoadError& e) {
        return {from_load_error(e)};
      } catch (const json::exception&) {
        // not JSON at all: check_pose_json says so below
      }
    }
    return check_pose_json(text, file, hands);
  }
  if (ext != ".npz") return {{file, "", "pose files must be .json or .npz, not '" + ext + "'"}};
  std::vector<SubjectProblem> out;
  std::map<std::string, std::vector<double>> values;
  std::set<std::string> unreadable;  // present but already reported
  try {
    geometry::NpzArchive npz(path);
    for (const auto& k : geometry::smplx_parameters()) {
      if (!npz.has(k.name)) continue;
      try {
        const auto a = npz.read(k.name);
        a.require_numeric();
        values[k.name] = a.to_doubles();
      } catch (const LoadError& e) {
        out.push_back(from_load_error(e));
        unreadable.insert(k.name);
      }
    }
  } catch (const LoadError& e) {
    out.push_back(from_load_error(e));
    return out;
  }
  check_pose_values(values, unreadable, file, hands, out);
  return out;
}

std::vector<SubjectProblem> check_subject(const fs::path& folder, const CheckOptions& options) {
  std::vector<SubjectProblem> out;
  Subject s;
  try {
    s = read_subject(folder);
  } catch (const LoadError& e) {
    out.push_back(from_load_error(e));
    return out;
  }
  const std::string manifest = (folder / kSubjectManifest).string();
  bool joint_map_checked = false;
  if (s.body.type != "builtin") {
    const auto body_path = folder / s.body.path;  // an absolute path stays itself
    if (!fs::exists(body_path)) {
      out.push_back({manifest, "body_model.path", "'" + s.body.path + "' does not exist"});
    } else {
      // The model must load as the stages load it: with the skin the manifest names, and with its
      // joint map, whose every rig joint must be in the rig.
      geometry::BodyLoadOptions load;
      load.skin = s.body.skin;
      if (!s.body.joint_map.empty()) load.joint_map = folder / s.body.joint_map;
      joint_map_checked = !s.body.joint_map.empty();
      try {
        const auto body = geometry::load_body(body_path, load);
        if (s.body.hands) {
          // A body that loaded is the one that poses the hands: its PCA space and mean hand.
          const size_t rows = body.smplx
                                  ? static_cast<size_t>(std::min(body.smplx->left_hand.components.rows(),
                                                                 body.smplx->right_hand.components.rows()))
                                  : 0;
          const bool mean = body.smplx && body.smplx->left_hand.mean.size() == 45 &&
                            body.smplx->right_hand.mean.size() == 45;
          const auto why = geometry::hand_convention_unsupported(*s.body.hands, rows, mean);
          if (!why.empty()) out.push_back({manifest, "body_model.hands", why});
        }
      } catch (const LoadError& e) {
        out.push_back(from_load_error(e));
      } catch (const std::invalid_argument& e) {
        out.push_back({manifest, "body_model", e.what()});
      }
    }
  }
  if (!s.body.joint_map.empty() && !joint_map_checked) {
    try {
      geometry::read_smplx_joint_map(folder / s.body.joint_map);
    } catch (const LoadError& e) {
      out.push_back(from_load_error(e));
    }
  }
  if (s.body.type == "builtin" && s.body.hands) {
    const auto why = geometry::hand_convention_unsupported(*s.body.hands, 0, false);
    if (!why.empty()) out.push_back({manifest, "body_model.hands", why});
  }
  // type "builtin": the built-in body needs no file and is generated deterministically in code
  // (geometry/builtin_body, tested there), so there is nothing of the subject's to check; building
  // it here would add its generation time (seconds) to every `ctrlavatar check`.

  std::set<std::string> names;
  for (size_t i = 0; i < s.frames.size(); ++i) {
    const auto& f = s.frames[i];
    const std::string where = "frame '" + f.name + "'";
    if (!names.insert(f.name).second) out.push_back({manifest, where, "the frame name is used twice"});
    const auto scan = folder / f.scan;
    const auto ext = scan.extension().string();
    if (!fs::exists(scan)) {
      out.push_back({manifest, where, "scan '" + f.scan + "' does not exist (missing frame)"});
    } else if (options.read_scans) {
      try {
        geometry::TriangleMesh mesh;
        if (ext == ".ply") {
          mesh = geometry::read_ply(scan);
        } else if (ext == ".obj") {
          mesh = geometry::read_obj(scan);
        } else if (ext == ".glb" || ext == ".gltf") {
          mesh = geometry::read_gltf_scan(scan);
        } else {
          out.push_back({scan.string(), "", "scans must be .ply, .obj, .glb or .gltf, not '" + ext + "'"});
        }
        if (mesh.vertex_count() > 0) {
          for (const auto& p : geometry::structural_problems(mesh))
            out.push_back({scan.string(), p.element, p.message});
          const auto degenerate = geometry::degenerate_triangles(mesh);
          if (!degenerate.empty())
            out.push_back({scan.string(), "face " + std::to_string(degenerate.front()),
                           std::to_string(degenerate.size()) +
                               " degenerate face(s) (repeated vertex or zero area); "
                               "they are dropped when the scan is used",
                           true});
        }
      } catch (const LoadError& e) {
        out.push_back(from_load_error(e));
      }
    }
    if (!fs::exists(folder / f.pose)) {
      out.push_back({manifest, where, "pose '" + f.pose + "' does not exist"});
    } else {
      for (auto& p : check_pose_file(folder / f.pose, s.body.hands)) out.push_back(std::move(p));
    }
  }
  for (const auto* list : {&s.train, &s.test})
    for (const auto& n : *list)
      if (!names.count(n))
        out.push_back({manifest, list == &s.train ? "split.train" : "split.test",
                       "names frame '" + n + "', which does not exist"});
  for (const auto& n : s.train)
    for (const auto& m : s.test)
      if (n == m) out.push_back({manifest, "split", "frame '" + n + "' is in both train and test", true});
  return out;
}

}  // namespace ctrlavatar
