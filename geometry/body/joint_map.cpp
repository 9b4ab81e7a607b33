#include "geometry/body/joint_map.hpp"

#include <algorithm>
#include <fstream>
#include <set>

#include <nlohmann/json.hpp>

#include "geometry/io/load_error.hpp"
#include "geometry/body/smplx_model.hpp"
#include "geometry/io/json_text.hpp"

namespace ctrlavatar::geometry {

std::vector<std::pair<std::string, std::string>> read_smplx_joint_map(const std::filesystem::path& path) {
  const std::string file = path.string();
  std::ifstream in(path);
  if (!in) throw LoadError(file, "", "cannot open file");
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(read_json_text(in, file));
  } catch (const nlohmann::json::exception& e) {
    throw LoadError(file, "", std::string("invalid JSON: ") + e.what());
  }
  std::vector<std::pair<std::string, std::string>> out;
  std::set<std::string> seen;
  auto add = [&](const std::string& smplx, const nlohmann::json& joint, const std::string& field) {
    const auto& names = smplx_joint_names();
    if (std::find(names.begin(), names.end(), smplx) == names.end())
      throw LoadError(file, field, "'" + smplx + "' is not a SMPL-X joint name");
    if (joint.is_null()) return;  // no counterpart on this rig
    if (!joint.is_string()) throw LoadError(file, field, "the rig joint must be a name or null");
    if (!seen.insert(smplx).second) throw LoadError(file, field, "'" + smplx + "' is mapped twice");
    out.emplace_back(smplx, joint.get<std::string>());
  };
  if (doc.is_object() && doc.contains("smplx_to_joint")) {
    const auto& list = doc["smplx_to_joint"];
    if (!list.is_array()) throw LoadError(file, "smplx_to_joint", "expected an array");
    for (size_t i = 0; i < list.size(); ++i) {
      const std::string field = "smplx_to_joint[" + std::to_string(i) + "]";
      if (!list[i].is_object() || !list[i].contains("smplx_name") || !list[i]["smplx_name"].is_string() ||
          !list[i].contains("joint"))
        throw LoadError(file, field, "expected {\"smplx_name\": ..., \"joint\": ...}");
      add(list[i]["smplx_name"].get<std::string>(), list[i]["joint"], field);
    }
  } else if (doc.is_object()) {
    for (const auto& [k, v] : doc.items()) add(k, v, k);
  } else {
    throw LoadError(file, "", "expected a JSON object");
  }
  if (out.empty()) throw LoadError(file, "", "the mapping maps no joint");
  return out;
}

}  // namespace ctrlavatar::geometry
