#include "geometry/avatar/geometry_preset.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>

#include "geometry/io/load_error.hpp"
#include "geometry/io/json_text.hpp"
#include "host/base/sha256.hpp"

namespace ctrlavatar::geometry {

// The preset files of geometry/avatar/presets/, embedded at build time (CMakeLists.txt).
const std::map<std::string, std::string>& embedded_geometry_presets();

namespace {

using nlohmann::json;

// Takes the keys of an object one by one and refuses, at the end, any it was not asked for.
class Fields {
 public:
  Fields(const json& j, std::string file, std::string where)
      : j_(j), file_(std::move(file)), where_(std::move(where)) {
    if (!j_.is_object()) throw LoadError(file_, where_.empty() ? "file" : where_, "must be an object");
  }
  const json& get(const std::string& key) {
    seen_.insert(key);
    if (!j_.contains(key)) throw LoadError(file_, path(key), "missing");
    return j_.at(key);
  }
  bool has(const std::string& key) const { return j_.contains(key); }
  double number(const std::string& key, double min, double max) {
    const json& v = get(key);
    if (!v.is_number() || !(v.get<double>() >= min && v.get<double>() <= max))
      throw LoadError(file_, path(key),
                      "must be a number in [" + std::to_string(min) + ", " + std::to_string(max) + "]");
    return v.get<double>();
  }
  size_t count(const std::string& key, size_t max = size_t(1) << 40) {
    const json& v = get(key);
    if (!v.is_number_unsigned() || v.get<size_t>() > max)
      throw LoadError(file_, path(key),
                      "must be a non-negative integer (at most " + std::to_string(max) + ")");
    return v.get<size_t>();
  }
  std::string text(const std::string& key) {
    const json& v = get(key);
    if (!v.is_string()) throw LoadError(file_, path(key), "must be a string");
    return v.get<std::string>();
  }
  void done() const {
    for (const auto& item : j_.items())
      if (!seen_.count(item.key())) throw LoadError(file_, path(item.key()), "unknown key");
  }
  std::string path(const std::string& key) const { return where_.empty() ? key : where_ + "." + key; }
  const std::string& file() const { return file_; }

 private:
  const json& j_;
  std::string file_, where_;
  std::set<std::string> seen_;
};

}  // namespace

json GeometryPreset::to_json() const {
  json j = {{"name", name},
            {"description", description},
            {"networks", networks},
            {"sampling",
             {{"body", sampling.body},
              {"face", sampling.face},
              {"hand_each", sampling.hand_each},
              {"uniform", sampling.uniform},
              {"surface", sampling.surface},
              {"noise", sampling.noise},
              {"padding", sampling.padding},
              {"pools", pools}}},
            {"frame", frame.to_json()},
            {"training",
             {{"steps", steps},
              {"points_per_step", points_per_step},
              {"lr", lr},
              {"clip", clip},
              {"warmup_steps", warmup_steps},
              {"final_lr_fraction", final_lr_fraction},
              {"checkpoint_every", checkpoint_every},
              {"log_every", log_every},
              {"broyden",
               {{"max_iterations", size_t(std::max(0, broyden.max_iterations))},
                {"converged", broyden.converged},
                {"diverged", broyden.diverged}}},
              {"weights",
               {{"occupancy", weights.occupancy},
                {"normal", weights.normal},
                {"bone", weights.bone},
                {"joint", weights.joint},
                {"surface", weights.surface}}}}},
            {"extraction",
             {{"resolution", size_t(extraction.resolution)},
              {"base_resolution", size_t(extraction.base_resolution)},
              {"padding", extraction.padding},
              {"margin", extraction.margin}}},
            {"prior",
             {{"occupancy_steps", prior.occupancy_steps},
              {"skinning_steps", prior.skinning_steps},
              {"batch", prior.batch},
              {"lr", prior.lr}}}};
  // Written only when set, so the presets and avatars from before the key keep their hashes.
  if (extraction.decimate_to > 0) j["extraction"]["decimate_to"] = extraction.decimate_to;
  if (extraction.hands != "field") j["extraction"]["hands"] = extraction.hands;
  if (fusion_frequencies != 4) j["networks"]["fusion_frequencies"] = fusion_frequencies;
  return j;
}

GeometryPreset GeometryPreset::from_json(const json& j, const std::string& file) {
  GeometryPreset p;
  Fields top(j, file, "");
  p.name = top.text("name");
  p.description = top.text("description");
  {
    const json& n = top.get("networks");
    Fields nets(n, file, "networks");
    if (n.is_object() && n.contains("fusion_frequencies")) {
      p.fusion_frequencies = nets.count("fusion_frequencies", 16);
      if (p.fusion_frequencies == 0)
        throw LoadError(file, "networks.fusion_frequencies", "must be at least 1");
    }
    for (const char* key : {"skinning", "occupancy", "f_cond", "f_delta"}) {
      try {
        (void)nn::MlpConfig::from_json(nets.get(key));
      } catch (const LoadError&) {
        throw;
      } catch (const std::exception& e) {
        throw LoadError(file, std::string("networks.") + key, e.what());
      }
    }
    nets.done();
    p.networks = n;
    p.networks.erase("fusion_frequencies");
  }
  {
    Fields s(top.get("sampling"), file, "sampling");
    p.sampling.body = s.count("body");
    p.sampling.face = s.count("face");
    p.sampling.hand_each = s.count("hand_each");
    p.sampling.uniform = s.count("uniform");
    p.sampling.surface = s.count("surface");
    p.sampling.noise = float(s.number("noise", 0, 1));
    p.sampling.padding = float(s.number("padding", 0, 10));
    p.pools = s.count("pools", 1000);
    if (p.pools == 0) throw LoadError(file, "sampling.pools", "must be at least 1");
    s.done();
  }
  p.frame = FrameSettings::from_json(top.get("frame"), file);
  {
    Fields t(top.get("training"), file, "training");
    p.steps = t.count("steps");
    p.points_per_step = t.count("points_per_step");
    p.lr = float(t.number("lr", 0, 1));
    p.clip = float(t.number("clip", 0, 1e6));
    p.warmup_steps = t.count("warmup_steps");
    p.final_lr_fraction = float(t.number("final_lr_fraction", 0, 1));
    p.checkpoint_every = t.count("checkpoint_every");
    if (p.checkpoint_every == 0) throw LoadError(file, "training.checkpoint_every", "must be at least 1");
    p.log_every = std::max<size_t>(1, t.count("log_every"));
    {
      Fields b(t.get("broyden"), file, "training.broyden");
      p.broyden = training_broyden_options();
      p.broyden.max_iterations = int(b.count("max_iterations", 1000));
      p.broyden.converged = float(b.number("converged", 0, 1));
      p.broyden.diverged = float(b.number("diverged", 0, 100));
      b.done();
    }
    {
      Fields w(t.get("weights"), file, "training.weights");
      p.weights.occupancy = float(w.number("occupancy", 0, 1e6));
      p.weights.normal = float(w.number("normal", 0, 1e6));
      p.weights.bone = float(w.number("bone", 0, 1e6));
      p.weights.joint = float(w.number("joint", 0, 1e6));
      p.weights.surface = float(w.number("surface", 0, 1e6));
      w.done();
    }
    t.done();
  }
  {
    Fields e(top.get("extraction"), file, "extraction");
    p.extraction.resolution = int(e.count("resolution", 512));
    p.extraction.base_resolution = int(e.count("base_resolution", 512));
    p.extraction.padding = float(e.number("padding", 0, 10));
    p.extraction.margin = e.number("margin", 0, 1e9);
    if (e.has("decimate_to")) {
      p.extraction.decimate_to = e.count("decimate_to", 100000000);
      if (p.extraction.decimate_to > 0 && p.extraction.decimate_to < 100)
        throw LoadError(file, "extraction.decimate_to", "must be 0 (off) or at least 100 vertices");
    }
    if (e.has("hands")) {
      p.extraction.hands = e.text("hands");
      if (p.extraction.hands != "field" && p.extraction.hands != "body") {
        const std::string& v = p.extraction.hands;  // echoed only when short
        throw LoadError(file, "extraction.hands",
                        "must be \"field\" or \"body\"" +
                            (v.size() <= 32 ? ", not \"" + v + "\""
                                            : " (a " + std::to_string(v.size()) + "-character string)"));
      }
    }
    if (p.extraction.resolution < 8 || p.extraction.base_resolution < 2)
      throw LoadError(file, "extraction.resolution", "must be at least 8 (base_resolution at least 2)");
    e.done();
  }
  {
    Fields pr(top.get("prior"), file, "prior");
    p.prior.occupancy_steps = pr.count("occupancy_steps", 1000000);
    p.prior.skinning_steps = pr.count("skinning_steps", 1000000);
    p.prior.batch = pr.count("batch", size_t(1) << 24);
    if (p.prior.batch == 0) throw LoadError(file, "prior.batch", "must be at least 1");
    p.prior.lr = float(pr.number("lr", 0, 1));
    pr.done();
  }
  top.done();
  return p;
}

float GeometryPreset::lr_at(size_t step) const {
  if (step < warmup_steps) return lr * float(step + 1) / float(warmup_steps + 1);
  const size_t span = steps > warmup_steps + 1 ? steps - warmup_steps - 1 : 1;
  const double t = std::min(1.0, double(step - warmup_steps) / double(span));
  const double pi = 3.14159265358979323846;
  return float(double(lr) * (final_lr_fraction + (1.0 - final_lr_fraction) * 0.5 * (1.0 + std::cos(pi * t))));
}

std::string GeometryPreset::hash() const { return to_hex(sha256(to_json().dump())); }

AvatarConfig GeometryPreset::avatar_config(const nn::KinematicTree& tree, bool idn) const {
  AvatarConfig c;
  c.skinning = nn::MlpConfig::from_json(networks.at("skinning"));
  c.skinning.output = tree.logits();
  c.occupancy = nn::MlpConfig::from_json(networks.at("occupancy"));
  c.f_cond = nn::MlpConfig::from_json(networks.at("f_cond"));
  c.f_delta = nn::MlpConfig::from_json(networks.at("f_delta"));
  c.fusion_frequencies = fusion_frequencies;
  c.idn = idn;
  c.validate(tree);
  return c;
}

std::vector<std::string> geometry_preset_names() {
  std::vector<std::string> names;
  for (const auto& [name, text] : embedded_geometry_presets()) names.push_back(name);
  return names;
}

const std::string& geometry_preset_text(const std::string& name) {
  const auto& all = embedded_geometry_presets();
  const auto it = all.find(name);
  if (it == all.end()) {
    std::string known;
    for (const auto& n : geometry_preset_names()) known += (known.empty() ? "" : ", ") + n;
    throw std::invalid_argument("unknown geometry preset '" + name + "' (the presets: " + known + ")");
  }
  return it->second;
}

GeometryPreset geometry_preset(const std::string& name) {
  return GeometryPreset::from_json(json::parse(geometry_preset_text(name)), "preset " + name);
}

GeometryPreset load_geometry_preset(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw LoadError(file.string(), "file", "cannot be opened");
  const std::string s = read_json_text(in, file.string());
  json j;
  try {
    j = json::parse(s);
  } catch (const json::parse_error& e) {
    throw LoadError(file.string(), "file", std::string("not valid JSON: ") + e.what());
  }
  return GeometryPreset::from_json(j, file.string());
}

}  // namespace ctrlavatar::geometry
