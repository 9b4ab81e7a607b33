#include "geometry/body/smplx_pose_schema.hpp"

#include <algorithm>

#include <nlohmann/json.hpp>

namespace ctrlavatar::geometry {

const std::vector<SmplxParameter>& smplx_parameters() {
  static const std::vector<SmplxParameter> table = {
      {"global_orient", 3, 3, true},    {"transl", 3, 3, true},
      {"body_pose", 63, 63, true},      {"jaw_pose", 3, 3, false},
      {"leye_pose", 3, 3, false},       {"reye_pose", 3, 3, false},
      {"left_hand_pose", 1, 45, false}, {"right_hand_pose", 1, 45, false},
      {"expression", 1, 100, false},    {"betas", 1, 300, false}};
  return table;
}

bool is_pose_metadata_key(const std::string& key) {
  return key == "up" || key == "metres_per_unit" || key == "fps";
}

std::vector<PoseSchemaProblem> check_smplx_parameters(const std::map<std::string, size_t>& widths,
                                                      PoseUse use,
                                                      const std::vector<std::string>& unreadable) {
  std::vector<PoseSchemaProblem> out;
  auto known = [](const std::string& name) {
    const auto& t = smplx_parameters();
    return std::any_of(t.begin(), t.end(), [&](const SmplxParameter& p) { return name == p.name; });
  };
  auto present = [&](const char* name) {
    return widths.count(name) || std::find(unreadable.begin(), unreadable.end(), name) != unreadable.end();
  };
  for (const auto& [name, n] : widths)
    if (!known(name) && !is_pose_metadata_key(name)) out.push_back({name, "unknown SMPL-X parameter"});
  for (const auto& p : smplx_parameters()) {
    const auto it = widths.find(p.name);
    if (it == widths.end()) {
      if (use == PoseUse::SubjectFrame && p.required_in_subject && !present(p.name))
        out.push_back({p.name, "is missing"});
      continue;
    }
    const size_t n = it->second;
    if (n < p.min_values || n > p.max_values) {
      const std::string expected = p.min_values == p.max_values
                                       ? std::to_string(p.min_values)
                                       : std::to_string(p.min_values) + " to " + std::to_string(p.max_values);
      out.push_back({p.name, "has " + std::to_string(n) + " values; expected " + expected});
    }
  }
  if (use == PoseUse::MotionFrame && !present("global_orient") && !present("body_pose"))
    out.push_back({"body_pose", "is missing (a frame needs at least global_orient or body_pose)"});
  const auto lh = widths.find("left_hand_pose"), rh = widths.find("right_hand_pose");
  if (lh != widths.end() && rh != widths.end() && (lh->second == 45) != (rh->second == 45))
    out.push_back({"right_hand_pose", "one hand is PCA and the other axis-angle (" +
                                          std::to_string(lh->second) + " vs " + std::to_string(rh->second) +
                                          " values)"});
  return out;
}

std::vector<PoseSchemaProblem> check_hand_convention(const std::map<std::string, size_t>& widths,
                                                     const HandConvention& hands) {
  std::vector<PoseSchemaProblem> out;
  const size_t want = hands.pca_components > 0 ? static_cast<size_t>(hands.pca_components) : 45;
  for (const char* name : {"left_hand_pose", "right_hand_pose"}) {
    const auto it = widths.find(name);
    if (it == widths.end() || it->second == want) continue;
    out.push_back({name, "has " + std::to_string(it->second) + " values; the subject's hands are " +
                             (hands.pca_components > 0 ? std::to_string(want) + " PCA coefficients"
                                                       : std::string("45 axis-angle values")) +
                             " (body_model.hands)"});
  }
  return out;
}

std::string hand_convention_unsupported(const HandConvention& hands, size_t pca_rows, bool has_mean_hand) {
  if (hands.pca_components < 0 || hands.pca_components > 45)
    return "pca_components is " + std::to_string(hands.pca_components) + "; expected 0 (axis-angle) to 45";
  if (hands.pca_components > 0 && static_cast<size_t>(hands.pca_components) > pca_rows)
    return "the hands are " + std::to_string(hands.pca_components) + " PCA coefficients but the body has " +
           (pca_rows ? std::to_string(pca_rows) + " hand PCA components" : std::string("no hand PCA space")) +
           " (an SMPL-X model file has one; the built-in body does not)";
  if (!hands.flat_hand_mean && !has_mean_hand)
    return "the hands are relative to the mean hand (flat_hand_mean false) but the body has no mean hand "
           "(an SMPL-X model file has one; the built-in body does not): posing them as flat hands would be "
           "wrong";
  return "";
}

bool flatten_pose_values(const nlohmann::json& value, std::vector<double>& out) {
  out.clear();
  if (!value.is_array() || value.empty()) return false;
  for (const auto& x : value) {
    if (x.is_number()) {
      out.push_back(x.get<double>());
    } else if (x.is_array() && !x.empty()) {
      for (const auto& y : x) {
        if (!y.is_number()) return false;
        out.push_back(y.get<double>());
      }
    } else {
      return false;
    }
  }
  return true;
}

namespace {

nlohmann::json values(const Eigen::Ref<const Eigen::VectorXd>& v) {
  nlohmann::json a = nlohmann::json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

}  // namespace

nlohmann::json smplx_pose_to_json(const SmplxPose& p) {
  nlohmann::json j;
  j["global_orient"] = values(p.global_orient);
  j["transl"] = values(p.transl);
  nlohmann::json body = nlohmann::json::array();
  for (int r = 0; r < 21; ++r)
    for (int c = 0; c < 3; ++c) body.push_back(p.body(r, c));
  j["body_pose"] = body;
  j["jaw_pose"] = values(p.jaw);
  j["leye_pose"] = values(p.left_eye);
  j["reye_pose"] = values(p.right_eye);
  j["left_hand_pose"] = values(p.left_hand);
  j["right_hand_pose"] = values(p.right_hand);
  if (p.expression.size()) j["expression"] = values(p.expression);
  if (p.betas.size()) j["betas"] = values(p.betas);
  return j;
}

}  // namespace ctrlavatar::geometry
