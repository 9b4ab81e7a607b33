#include "host/stages/report.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "host/base/atomic_file.hpp"
#include "host/base/json_depth.hpp"
#include "render/plot.hpp"

namespace ctrlavatar {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// The stages that make each part, in one place (the "not built" lines name them).
constexpr const char* kSynth = "ctrlavatar synth";
constexpr const char* kTrain = "ctrlavatar train-geometry";
constexpr const char* kTrainNoIdn = "ctrlavatar train-geometry --no-idn";
constexpr const char* kEvaluate = "the evaluation stage";
constexpr const char* kTexture = "the texture stage";
constexpr const char* kAnimate = "the animation stage";
constexpr const char* kExport = "the export stage";
constexpr const char* kDemo = "tools/demo.sh";

// Acceptance thresholds (../shared/spec/REFERENCE.md; the issue): on the test frames, the avatar's
// mean Chamfer distance and its normal consistency over the whole body.
constexpr double kMaxMeanCdMm = 6.0;
constexpr double kMinNc = 0.93;
constexpr double kMinFoldRemoved = 0.30;  // of the distance pure LBS leaves in the fold region

// ---- the document: blocks rendered twice, as Markdown and as HTML ----
struct Block {
  enum Kind { Heading, Text, Table, Image, Gallery, NotBuilt, Unreadable, Viewer } kind;
  std::string text;                                         // heading, paragraph, not-built line, problem
  std::vector<std::string> header;                          // Table
  std::vector<std::vector<std::string>> rows;               // Table
  std::vector<std::pair<std::string, std::string>> images;  // Image/Gallery: (relative path, caption)
  std::string glb_base64;                                   // Viewer
};

struct Document {
  std::vector<Block> blocks;
  ReportSummary summary;
  const fs::path dir;

  explicit Document(fs::path d) : dir(std::move(d)) {}
  void heading(const std::string& t) { blocks.push_back({Block::Heading, t, {}, {}, {}, {}}); }
  void text(const std::string& t) { blocks.push_back({Block::Text, t, {}, {}, {}, {}}); }
  void table(std::vector<std::string> header, std::vector<std::vector<std::string>> rows) {
    blocks.push_back({Block::Table, {}, std::move(header), std::move(rows), {}, {}});
  }
  void image(const std::string& path, const std::string& caption) {
    blocks.push_back({Block::Image, {}, {}, {}, {{path, caption}}, {}});
    summary.shown.push_back(path);
  }
  void gallery(std::vector<std::pair<std::string, std::string>> images) {
    for (const auto& i : images) summary.shown.push_back(i.first);
    blocks.push_back({Block::Gallery, {}, {}, {}, std::move(images), {}});
  }
  void not_built(const std::string& what, const std::string& stage) {
    const std::string line = what + " (" + stage + ")";
    blocks.push_back({Block::NotBuilt, line, {}, {}, {}, {}});
    summary.not_built.push_back(line);
  }
  void unreadable(const std::string& relative, const std::string& problem) {
    const std::string line = relative + ": " + problem;
    blocks.push_back({Block::Unreadable, line, {}, {}, {}, {}});
    summary.problems.push_back(line);
  }
  bool has(const std::string& relative) const { return fs::exists(dir / relative); }
  bool has_file(const std::string& relative) const { return fs::is_regular_file(dir / relative); }
};

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open the file");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// A JSON file of the folder, or nothing (with an "unreadable" line) when it does not parse.
std::optional<json> read_json(Document& doc, const std::string& relative) {
  try {
    const std::string text = read_text(doc.dir / relative);
    const JsonNesting nesting = scan_json_nesting(text);
    if (nesting.too_deep())
      throw std::runtime_error("nests deeper than " + std::to_string(kMaxJsonDepth) + " levels");
    json j = json::parse(text, nullptr, false);
    if (j.is_discarded()) throw std::runtime_error("is not valid JSON");
    return j;
  } catch (const std::exception& e) {
    doc.unreadable(relative, e.what());
    return std::nullopt;
  }
}

std::string fixed(double v, int decimals) {
  if (!std::isfinite(v)) return "—";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

std::string scalar_text(const json& v) {
  if (v.is_string()) return v.get<std::string>();
  if (v.is_boolean()) return v.get<bool>() ? "true" : "false";
  if (v.is_null()) return "—";
  if (v.is_number_integer() || v.is_number_unsigned()) return v.dump();
  if (v.is_number()) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.6g", v.get<double>());
    return buf;
  }
  if (v.is_array()) return "[" + std::to_string(v.size()) + " values]";
  return "{" + std::to_string(v.size()) + " keys}";
}

// Key/value rows of an object, nested objects one level deep as "outer.inner".
std::vector<std::vector<std::string>> key_values(const json& j, size_t limit = 60) {
  std::vector<std::vector<std::string>> rows;
  if (!j.is_object()) return rows;
  for (const auto& [key, value] : j.items()) {
    if (rows.size() >= limit) break;
    if (value.is_object() && !value.empty() && value.size() <= 16) {
      for (const auto& [inner, v] : value.items()) rows.push_back({key + "." + inner, scalar_text(v)});
    } else {
      rows.push_back({key, scalar_text(value)});
    }
  }
  return rows;
}

std::string human_size(uintmax_t bytes) {
  if (bytes >= (1u << 20)) return fixed(static_cast<double>(bytes) / (1 << 20), 1) + " MiB";
  if (bytes >= (1u << 10)) return fixed(static_cast<double>(bytes) / (1 << 10), 1) + " KiB";
  return std::to_string(bytes) + " B";
}

// PNGs in a folder of DIR, by name (the frames and renders are numbered).
std::vector<std::string> pngs_in(const Document& doc, const std::string& relative) {
  std::vector<std::string> found;
  std::error_code ec;
  if (!fs::is_directory(doc.dir / relative, ec)) return found;
  for (const auto& entry : fs::directory_iterator(doc.dir / relative, ec))
    if (entry.is_regular_file() && entry.path().extension() == ".png")
      found.push_back(relative + "/" + entry.path().filename().string());
  std::sort(found.begin(), found.end());
  return found;
}

// "element vertex N" and "element face N" from a PLY header (the body is not read).
std::string ply_counts(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::string line, vertices = "?", faces = "?";
  for (int i = 0; i < 64 && std::getline(in, line); ++i) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.rfind("element vertex ", 0) == 0) vertices = line.substr(15);
    if (line.rfind("element face ", 0) == 0) faces = line.substr(13);
    if (line == "end_header") break;
  }
  return vertices + " vertices, " + faces + " faces";
}

// Copies a file of the machine into DIR/report_assets (atomically); false when it is missing.
bool copy_asset(const fs::path& from, const fs::path& to) {
  if (!fs::is_regular_file(from)) return false;
  write_file_atomically(to, read_text(from));
  return true;
}

std::string base64(const std::string& bytes) {
  static const char* alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t v = (static_cast<uint8_t>(bytes[i]) << 16) | (static_cast<uint8_t>(bytes[i + 1]) << 8) |
                       static_cast<uint8_t>(bytes[i + 2]);
    for (int k = 3; k >= 0; --k) out += alphabet[(v >> (6 * k)) & 63];
  }
  if (i < bytes.size()) {
    uint32_t v = static_cast<uint8_t>(bytes[i]) << 16;
    if (i + 1 < bytes.size()) v |= static_cast<uint8_t>(bytes[i + 1]) << 8;
    out += alphabet[(v >> 18) & 63];
    out += alphabet[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? alphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

// ---- the sections ----

void run_section(Document& doc) {
  doc.heading("Run");
  if (doc.has_file("device.json")) {
    if (const auto j = read_json(doc, "device.json")) {
      doc.text("Device (device.json):");
      doc.table({"field", "value"}, key_values(*j));
    }
  } else {
    doc.not_built("device.json: the device, CPU model, peak GFLOP/s and bandwidth", kDemo);
  }
  if (doc.has_file("timings.json")) {
    if (const auto j = read_json(doc, "timings.json")) {
      // {"stages": {name: seconds | {"seconds": s}}} or the same object at the top.
      const json& stages = j->contains("stages") ? (*j)["stages"] : *j;
      std::vector<std::vector<std::string>> rows;
      double total = 0;
      auto add = [&](const std::string& name, const json& v) {
        const json& s = v.is_object() && v.contains("seconds") ? v["seconds"] : v;
        if (!s.is_number()) return;
        total += s.get<double>();
        rows.push_back({name, fixed(s.get<double>(), 1)});
      };
      if (stages.is_object()) {
        for (const auto& [name, v] : stages.items()) add(name, v);
      } else if (stages.is_array()) {
        for (const auto& v : stages)
          if (v.is_object() && v.contains("stage")) add(scalar_text(v["stage"]), v);
      }
      if (rows.empty()) {
        doc.unreadable("timings.json", "no stage with a number of seconds");
      } else {
        rows.push_back({"total", fixed(total, 1)});
        doc.text("Time per stage (timings.json):");
        doc.table({"stage", "seconds"}, rows);
      }
    }
  } else {
    doc.not_built("timings.json: seconds per stage", kDemo);
  }
}

void subject_section(Document& doc) {
  doc.heading("Subject");
  if (!doc.has("subject")) {
    doc.not_built("subject/: the synthetic subject", kSynth);
    return;
  }
  if (doc.has_file("subject/subject.json")) {
    if (const auto j = read_json(doc, "subject/subject.json")) {
      std::vector<std::vector<std::string>> rows;
      if (j->contains("body_model") && (*j)["body_model"].is_object() && (*j)["body_model"].contains("type"))
        rows.push_back({"body model", scalar_text((*j)["body_model"]["type"])});
      if (j->contains("frames") && (*j)["frames"].is_array())
        rows.push_back({"frames", std::to_string((*j)["frames"].size())});
      if (j->contains("split") && (*j)["split"].is_object())
        for (const char* part : {"train", "test"})
          if ((*j)["split"].contains(part) && (*j)["split"][part].is_array())
            rows.push_back({std::string(part) + " frames", std::to_string((*j)["split"][part].size())});
      doc.table({"subject.json", "value"}, rows);
    }
  } else {
    doc.not_built("subject/subject.json: the manifest", kSynth);
  }
  if (doc.has_file("subject/contact_sheet.png"))
    doc.image("subject/contact_sheet.png",
              "The subject: its canonical surface, then every frame (front view, one scale).");
  else
    doc.not_built("subject/contact_sheet.png: the contact sheet", kSynth);
  std::vector<std::vector<std::string>> truth;
  for (const char* f :
       {"canonical.ply", "canonical.obj", "atlas.png", "synth.json", "canonical_layers.json"}) {
    const std::string rel = std::string("subject/ground_truth/") + f;
    if (!doc.has_file(rel)) continue;
    truth.push_back({rel, std::string(f) == "canonical.ply" ? ply_counts(doc.dir / rel)
                                                            : human_size(fs::file_size(doc.dir / rel))});
  }
  if (truth.empty())
    doc.not_built("subject/ground_truth/: the canonical surface and atlas", kSynth);
  else
    doc.table({"ground truth", "size"}, truth);
}

// The loss picture of a training folder: its own loss.png, else drawn here from loss.jsonl.
void loss_picture(Document& doc, const std::string& folder, const std::string& title,
                  const std::string& stage) {
  const std::string png = folder + "/loss.png", jsonl = folder + "/loss.jsonl";
  if (doc.has_file(png)) {
    doc.image(png, title);
    return;
  }
  if (!doc.has_file(jsonl)) {
    doc.not_built(folder + "/loss.jsonl: the training log", stage);
    return;
  }
  std::string name = folder;
  std::replace(name.begin(), name.end(), '/', '_');
  const std::string drawn = "report_assets/" + name + "_loss.png";
  try {
    render::write_loss_plot_png(doc.dir / jsonl, doc.dir / drawn, title);
    doc.image(drawn, title + " (drawn by the report from " + jsonl + ")");
  } catch (const std::exception& e) {
    doc.unreadable(jsonl, e.what());
  }
}

void avatar_section(Document& doc, const std::string& folder, const std::string& heading,
                    const std::string& stage) {
  doc.heading(heading);
  if (!doc.has(folder)) {
    doc.not_built(folder + "/: the trained avatar", stage);
    return;
  }
  if (doc.has_file(folder + "/avatar.json")) {
    if (const auto j = read_json(doc, folder + "/avatar.json"))
      doc.table({"avatar.json", "value"}, key_values(*j));
  } else {
    doc.not_built(folder + "/avatar.json: the avatar's description", stage);
  }
  loss_picture(doc, folder, heading + ": training loss", stage);
  const std::string mesh = folder + "/canonical.ply";
  if (doc.has_file(mesh))
    doc.table({"canonical mesh", "size"}, {{mesh, ply_counts(doc.dir / mesh)}});
  else
    doc.not_built(mesh + ": the extracted canonical surface", stage);
}

// A row's regions: {"regions": {...}} or the regions themselves.
const json* region_of(const json& row, const char* region) {
  // `ctrlavatar eval` writes the means over the frames as "mean" (docs/formats.md "Eval metrics").
  const json& regions = row.contains("regions") ? row["regions"] : row.contains("mean") ? row["mean"] : row;
  if (!regions.is_object() || !regions.contains(region) || !regions[region].is_object()) return nullptr;
  return &regions[region];
}

double number_of(const json* region, std::initializer_list<const char*> keys) {
  if (!region) return NAN;
  for (const char* k : keys)
    if (region->contains(k) && (*region)[k].is_number()) return (*region)[k].get<double>();
  return NAN;
}

void evaluation_section(Document& doc) {
  doc.heading("Evaluation");
  if (!doc.has_file("eval/metrics.json")) {
    doc.not_built("eval/metrics.json: CD, CD-MAX, NC and IoU per method on the test frames", kEvaluate);
    return;
  }
  const auto j = read_json(doc, "eval/metrics.json");
  if (!j) return;
  // rows: [{"name", "regions"|regions...}] or {name: {...}}.
  std::vector<std::pair<std::string, const json*>> rows;
  if (j->contains("rows") && (*j)["rows"].is_array()) {
    for (const json& r : (*j)["rows"])
      if (r.is_object() && r.contains("name")) rows.push_back({scalar_text(r["name"]), &r});
  } else if (j->contains("rows") && (*j)["rows"].is_object()) {
    for (const auto& [name, r] : (*j)["rows"].items())
      if (r.is_object()) rows.push_back({name, &r});
  }
  if (rows.empty()) {
    doc.unreadable("eval/metrics.json", "no \"rows\" (an array of {name, regions} or an object of rows)");
    return;
  }
  if (j->contains("frames") && (*j)["frames"].is_array())
    doc.text("Test frames: " + std::to_string((*j)["frames"].size()) + ".");
  std::vector<std::vector<std::string>> table;
  for (const auto& [name, row] : rows) {
    std::vector<std::string> cells = {name};
    for (const char* region : {"all", "hands", "face"}) {
      const json* r = region_of(*row, region);
      cells.push_back(fixed(number_of(r, {"cd_mm"}), 2));
      cells.push_back(fixed(number_of(r, {"cd_max_mm"}), 2));
      cells.push_back(fixed(number_of(r, {"nc"}), 3));
      cells.push_back(fixed(number_of(r, {"iou", "volume_iou", "iou_volume", "iou_box"}), 3));
    }
    table.push_back(cells);
  }
  std::vector<std::string> header = {"method"};
  for (const char* region : {"all", "hands", "face"})
    for (const char* m : {"CD mm", "CD-MAX mm", "NC", "IoU"}) header.push_back(std::string(region) + " " + m);
  doc.text("Mean over the test frames (— : not measured). CD and CD-MAX in millimetres.");
  doc.table(header, table);

  // The acceptance checks, on the avatar's whole-body row.
  const json* avatar = nullptr;
  for (const auto& [name, row] : rows)
    if (name == "avatar") avatar = region_of(*row, "all");
  std::vector<std::vector<std::string>> checks;
  auto check = [&](const std::string& what, double value, const std::string& relation, double threshold,
                   int decimals) {
    if (!std::isfinite(value)) {
      checks.push_back({what, "—", relation + " " + fixed(threshold, decimals), "not measured"});
      return;
    }
    const bool pass = relation == "<="   ? value <= threshold
                      : relation == "<"  ? value < threshold
                      : relation == "==" ? value == threshold
                                         : value >= threshold;
    doc.summary.checks.push_back({what, value, relation, threshold, pass});
    checks.push_back(
        {what, fixed(value, decimals), relation + " " + fixed(threshold, decimals), pass ? "pass" : "FAIL"});
  };
  check("test-frame mean CD (mm)", number_of(avatar, {"cd_mm"}), "<=", kMaxMeanCdMm, 2);
  check("test-frame NC", number_of(avatar, {"nc"}), ">=", kMinNc, 3);
  // The IDN in the fold region (eval.hpp): below the --no-idn baseline, and ≥ 30% of what pure
  // LBS (the oracle) leaves removed.
  const json* folds = j->contains("folds") && (*j)["folds"].is_object() ? &(*j)["folds"] : nullptr;
  if (folds) {
    const double av = number_of(folds, {"avatar_mm"}), base = number_of(folds, {"baseline_mm"});
    check("fold region: share of the oracle's (pure LBS) distance removed",
          number_of(folds, {"removed_fraction_of_oracle"}), ">=", kMinFoldRemoved, 2);
    if (std::isfinite(base)) check("fold region: avatar − --no-idn baseline (mm)", av - base, "<", 0.0, 2);
  }
  // The canonical mesh (geometry/avatar/canonical_checks.hpp).
  const json* canonical = j->contains("canonical") && (*j)["canonical"].is_object() &&
                                  (*j)["canonical"].contains("avatar") &&
                                  (*j)["canonical"]["avatar"].is_object()
                              ? &(*j)["canonical"]["avatar"]
                              : nullptr;
  if (canonical) {
    const json& t = (*canonical).contains("thresholds") ? (*canonical)["thresholds"] : json::object();
    auto threshold = [&](const char* key, double fallback) {
      return t.contains(key) && t[key].is_number() ? t[key].get<double>() : fallback;
    };
    check("canonical mesh: share of the extracted area kept", number_of(canonical, {"kept_area_fraction"}),
          ">=", threshold("min_kept_area_fraction", 0.99), 4);
    check("canonical mesh: Euler characteristic", number_of(canonical, {"euler_characteristic"}),
          "==", threshold("euler_characteristic", 2), 0);
    const json* hands = (*canonical).contains("hands") ? &(*canonical)["hands"] : nullptr;
    for (const char* side : {"left", "right"}) {
      const json* h = hands && hands->contains(side) ? &(*hands)[side] : nullptr;
      check(std::string("canonical mesh: ") + side + " hand, fingers apart beyond the knuckles",
            number_of(h, {"fingers_apart"}), ">=", threshold("fingers_per_hand", 5), 0);
    }
  }
  doc.text(
      "Acceptance (row \"avatar\", whole body; the fold region and the canonical mesh as `ctrlavatar eval` "
      "measures them, docs/geometry-stage.md):");
  doc.table({"check", "value", "threshold", "result"}, checks);
}

void texture_section(Document& doc) {
  doc.heading("Texture");
  // The texture stage writes into the avatar (avatar/texture/); a folder of its own also counts.
  const std::string tex = doc.has("texture") || !doc.has("avatar/texture") ? "texture" : "avatar/texture";
  if (!doc.has(tex)) {
    doc.not_built("texture/: the texture stage's log and renders", kTexture);
    return;
  }
  loss_picture(doc, tex, "Texture: training loss", kTexture);
  const std::vector<std::string> renders = pngs_in(doc, tex + "/renders");
  if (renders.empty()) {
    doc.not_built("texture/renders/*.png: renders of the textured avatar", kTexture);
    return;
  }
  std::vector<std::pair<std::string, std::string>> shown;
  for (size_t i = 0; i < renders.size() && i < 12; ++i)
    shown.push_back({renders[i], fs::path(renders[i]).stem().string()});
  doc.text(std::to_string(renders.size()) + " renders" +
           (renders.size() > 12 ? " (the first 12 shown)." : "."));
  doc.gallery(shown);
}

// The frames of one `ctrlavatar animate` run in `folder` (its PNGs in renders/, older runs in frames/).
void animation_section(Document& doc, const std::string& folder, const std::string& title,
                       const std::string& what) {
  doc.heading(title);
  std::vector<std::string> frames = pngs_in(doc, folder + "/frames");
  if (frames.empty()) frames = pngs_in(doc, folder + "/renders");
  if (frames.empty()) {
    doc.not_built(folder + "/renders/*.png: " + what, kAnimate);
    return;
  }
  // At most 8, evenly spaced, first and last included.
  std::vector<std::pair<std::string, std::string>> shown;
  const size_t n = std::min<size_t>(8, frames.size());
  for (size_t k = 0; k < n; ++k) {
    const size_t i = n == 1 ? 0 : k * (frames.size() - 1) / (n - 1);
    shown.push_back({frames[i], fs::path(frames[i]).stem().string()});
  }
  doc.text(std::to_string(frames.size()) + " frames" +
           (frames.size() > n ? " (" + std::to_string(n) + " evenly spaced shown)." : "."));
  doc.gallery(shown);
}

void export_section(Document& doc, const ReportRequest& request) {
  doc.heading("Export");
  const std::string glb = "export/avatar.glb";
  if (!doc.has_file(glb)) {
    doc.not_built(glb + ": the animatable avatar as glTF", kExport);
    return;
  }
  std::string bytes;
  try {
    bytes = read_text(doc.dir / glb);
    if (bytes.size() < 12 || bytes.compare(0, 4, "glTF") != 0)
      throw std::runtime_error("is not a binary glTF (no 'glTF' magic)");
  } catch (const std::exception& e) {
    doc.unreadable(glb, e.what());
    return;
  }
  doc.table({"file", "size"}, {{glb, human_size(bytes.size())}});
  const fs::path three = request.three_dir / "three.min.js",
                 loader = request.three_dir / "examples/js/loaders/GLTFLoader.js";
  if (!fs::is_regular_file(three) || !fs::is_regular_file(loader)) {
    doc.not_built(
        "the interactive viewer: " + (fs::is_regular_file(three) ? loader : three).string() + " is missing",
        "apt-get install libjs-three");
    return;
  }
  copy_asset(three, doc.dir / "report_assets/three.min.js");
  copy_asset(loader, doc.dir / "report_assets/GLTFLoader.js");
  doc.blocks.push_back({Block::Viewer, {}, {}, {}, {}, base64(bytes)});
  doc.summary.shown.push_back(glb);
  doc.summary.viewer = true;
}

// ---- Markdown ----
std::string md_cell(std::string s) {
  for (size_t p = 0; (p = s.find('|', p)) != std::string::npos; p += 2) s.replace(p, 1, "\\|");
  return s;
}

std::string to_markdown(const Document& doc) {
  std::ostringstream out;
  out << "# ctrlavatar report: " << doc.dir.filename().string() << "\n\n";
  for (const Block& b : doc.blocks) {
    switch (b.kind) {
      case Block::Heading:
        out << "## " << b.text << "\n\n";
        break;
      case Block::Text:
        out << b.text << "\n\n";
        break;
      case Block::NotBuilt:
        out << "**not built:** " << b.text << "\n\n";
        break;
      case Block::Unreadable:
        out << "**unreadable:** " << b.text << "\n\n";
        break;
      case Block::Table: {
        out << "|";
        for (const auto& h : b.header) out << " " << md_cell(h) << " |";
        out << "\n|";
        for (size_t i = 0; i < b.header.size(); ++i) out << "---|";
        out << "\n";
        for (const auto& row : b.rows) {
          out << "|";
          for (const auto& c : row) out << " " << md_cell(c) << " |";
          out << "\n";
        }
        out << "\n";
        break;
      }
      case Block::Image:
      case Block::Gallery:
        for (const auto& [path, caption] : b.images) out << "![" << caption << "](" << path << ")\n";
        out << "\n";
        break;
      case Block::Viewer:
        out << "An interactive viewer of export/avatar.glb is in report.html.\n\n";
        break;
    }
  }
  return out.str();
}

// ---- HTML ----
std::string escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

// The viewer: three.js r111 (global THREE; GLTFLoader from examples/js). The glb comes from the
// base64 text of <script id="avatar-glb">. Camera framing: the model's bounding box at rest, seen
// from +Z (the subject faces +Z) with a 35° vertical field of view, 1.4× the distance that fits it.
// Before three.js loads: every error, uncaught exception and console.error/warn (three.js's own
// complaints) is also logged with a marker, because headless Chromium logs every console level
// alike, and shown on the page.
constexpr const char* kViewerGuard = R"JS(
(function () {
  const status = document.getElementById('viewer-status');
  window.ctrlavatarViewerFail = function (what) {
    console.log('CTRLAVATAR_VIEWER_ERROR ' + what);
    status.textContent = 'viewer error: ' + what;
  };
  window.addEventListener('error', function (e) { window.ctrlavatarViewerFail(e.message || String(e)); });
  window.addEventListener('unhandledrejection', function (e) { window.ctrlavatarViewerFail('unhandled rejection: ' + e.reason); });
  const error = console.error.bind(console), warn = console.warn.bind(console);
  console.error = function () { error.apply(null, arguments); console.log('CTRLAVATAR_VIEWER_ERROR ' + Array.from(arguments).join(' ')); };
  console.warn = function () { warn.apply(null, arguments); console.log('CTRLAVATAR_VIEWER_WARNING ' + Array.from(arguments).join(' ')); };
})();
)JS";

constexpr const char* kViewerScript = R"JS(
(function () {
  const params = new URLSearchParams(window.location.search);
  const fixedTime = params.has('t') ? parseFloat(params.get('t')) : null;
  const freeze = params.get('freeze') === '1';
  const status = document.getElementById('viewer-status');
  const fail = window.ctrlavatarViewerFail;
  if (params.get('viewer') === 'only') document.body.classList.add('viewer-only');
  if (typeof THREE === 'undefined' || typeof THREE.GLTFLoader === 'undefined') { fail('three.js did not load'); return; }
  const canvas = document.getElementById('viewer');
  const size = /^(\d+)x(\d+)$/.exec(params.get('size') || '');  // a fixed canvas size (stills, tests)
  if (size) { canvas.style.width = size[1] + 'px'; canvas.style.height = size[2] + 'px'; }
  const width = canvas.clientWidth, height = canvas.clientHeight;
  const renderer = new THREE.WebGLRenderer({canvas: canvas, antialias: !freeze, preserveDrawingBuffer: true});
  renderer.setPixelRatio(freeze ? 1 : (window.devicePixelRatio || 1));
  renderer.setSize(width, height, false);
  renderer.setClearColor(0xf0f0f0);
  const scene = new THREE.Scene();
  scene.add(new THREE.HemisphereLight(0xffffff, 0x606060, 1.0));
  const sun = new THREE.DirectionalLight(0xffffff, 0.7);
  sun.position.set(1, 2, 3);
  scene.add(sun);
  const text = document.getElementById('avatar-glb').textContent.trim();
  const binary = atob(text);
  const bytes = new Uint8Array(binary.length);
  for (let i = 0; i < binary.length; ++i) bytes[i] = binary.charCodeAt(i);
  new THREE.GLTFLoader().parse(bytes.buffer, '', function (gltf) {
    const root = gltf.scene;
    scene.add(root);
    root.traverse(function (o) { if (o.isMesh) o.frustumCulled = false; });  // skinned bounds are the rest pose's
    root.updateMatrixWorld(true);
    const box = new THREE.Box3().setFromObject(root);
    const centre = box.getCenter(new THREE.Vector3()), size = box.getSize(new THREE.Vector3());
    const fov = 35, aspect = width / height, half = Math.tan(fov * Math.PI / 360);
    const fit = Math.max(size.y / 2 / half, size.x / 2 / (half * aspect), 1e-3);
    let distance = 1.4 * fit + size.z / 2;
    const camera = new THREE.PerspectiveCamera(fov, aspect, distance / 100, distance * 100);
    let azimuth = 0, elevation = 0;
    function place() {
      camera.position.set(centre.x + distance * Math.sin(azimuth) * Math.cos(elevation), centre.y + distance * Math.sin(elevation),
                          centre.z + distance * Math.cos(azimuth) * Math.cos(elevation));
      camera.lookAt(centre);
      camera.updateMatrixWorld(true);
    }
    place();
    const mixer = new THREE.AnimationMixer(root);
    const clip = gltf.animations.length ? gltf.animations[0] : null;
    const action = clip ? mixer.clipAction(clip) : null;
    if (action) action.play();
    mixer.update(0);
    if (action && fixedTime !== null) { action.time = fixedTime; mixer.update(0); }
    status.textContent = clip ? ('animation "' + clip.name + '", ' + clip.duration.toFixed(2) + ' s, ' + gltf.animations.length + ' in the file')
                              : 'no animation in the file';
    renderer.render(scene, camera);
    console.log('CTRLAVATAR_VIEWER_CAMERA ' + JSON.stringify({
      width: renderer.domElement.width, height: renderer.domElement.height,
      projection: Array.from(camera.projectionMatrix.elements), view: Array.from(camera.matrixWorldInverse.elements),
      time: action ? action.time : null, duration: clip ? clip.duration : null}));
    console.log('CTRLAVATAR_VIEWER_READY');
    if (freeze) return;
    // Drag to turn, wheel to zoom, space to pause.
    window.addEventListener('resize', function () {
      const w = canvas.clientWidth, h = canvas.clientHeight;
      renderer.setSize(w, h, false);
      camera.aspect = w / h;
      camera.updateProjectionMatrix();
    });
    let playing = true, dragging = false, lastX = 0, lastY = 0;
    canvas.addEventListener('pointerdown', function (e) { dragging = true; lastX = e.clientX; lastY = e.clientY; });
    window.addEventListener('pointerup', function () { dragging = false; });
    window.addEventListener('pointermove', function (e) {
      if (!dragging) return;
      azimuth -= (e.clientX - lastX) * 0.01;
      elevation = Math.max(-1.4, Math.min(1.4, elevation + (e.clientY - lastY) * 0.01));
      lastX = e.clientX; lastY = e.clientY;
      place();
    });
    canvas.addEventListener('wheel', function (e) { e.preventDefault(); distance *= Math.exp(e.deltaY * 0.001); place(); }, {passive: false});
    window.addEventListener('keydown', function (e) { if (e.code === 'Space') { playing = !playing; e.preventDefault(); } });
    const clock = new THREE.Clock();
    (function frame() {
      requestAnimationFrame(frame);
      const dt = clock.getDelta();
      if (playing) mixer.update(dt);
      renderer.render(scene, camera);
    })();
  }, function (error) { fail('the glb did not load: ' + (error && error.message ? error.message : error)); });
})();
)JS";

std::string to_html(const Document& doc) {
  std::ostringstream out;
  const std::string title = "ctrlavatar report: " + doc.dir.filename().string();
  out << "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" << escape(title)
      << "</title>\n<style>\n"
      << "body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}\n"
      << "table{border-collapse:collapse;margin:0.5em 0 1em}td,th{border:1px solid #bbb;padding:2px "
         "8px;text-align:left}\n"
      << "th{background:#eee}.missing{color:#a40;font-weight:bold}.unreadable{color:#c00;font-weight:bold}\n"
      << "figure{display:inline-block;margin:4px}figure img{max-width:100%}.gallery img{max-width:240px}\n"
      << "#viewer{width:800px;height:600px;display:block;border:1px solid #bbb}\n"
      << "body.viewer-only{margin:0;padding:0;max-width:none;overflow:hidden}body.viewer-only>*{display:none}"
         "\n"
      << "body.viewer-only>#viewer-box{display:block}body.viewer-only #viewer-status{display:none}\n"
      << "body.viewer-only #viewer{position:fixed;left:0;top:0;width:100vw;height:100vh;border:0}\n"
      << ".pass{color:#070}.fail{color:#c00;font-weight:bold}\n</style></head><body>\n<h1>" << escape(title)
      << "</h1>\n";
  bool viewer = false;
  for (const Block& b : doc.blocks) {
    switch (b.kind) {
      case Block::Heading:
        out << "<h2>" << escape(b.text) << "</h2>\n";
        break;
      case Block::Text:
        out << "<p>" << escape(b.text) << "</p>\n";
        break;
      case Block::NotBuilt:
        out << "<p class=\"missing\">not built: " << escape(b.text) << "</p>\n";
        break;
      case Block::Unreadable:
        out << "<p class=\"unreadable\">unreadable: " << escape(b.text) << "</p>\n";
        break;
      case Block::Table: {
        out << "<table><tr>";
        for (const auto& h : b.header) out << "<th>" << escape(h) << "</th>";
        out << "</tr>\n";
        for (const auto& row : b.rows) {
          out << "<tr>";
          for (const auto& c : row) {
            const char* cls = c == "pass" ? " class=\"pass\"" : c == "FAIL" ? " class=\"fail\"" : "";
            out << "<td" << cls << ">" << escape(c) << "</td>";
          }
          out << "</tr>\n";
        }
        out << "</table>\n";
        break;
      }
      case Block::Image:
      case Block::Gallery:
        out << "<div" << (b.kind == Block::Gallery ? " class=\"gallery\"" : "") << ">";
        for (const auto& [path, caption] : b.images)
          out << "<figure><a href=\"" << escape(path) << "\"><img src=\"" << escape(path) << "\" alt=\""
              << escape(caption) << "\"></a><figcaption>" << escape(caption) << "</figcaption></figure>";
        out << "</div>\n";
        break;
      case Block::Viewer:
        viewer = true;
        out << "<div id=\"viewer-box\"><canvas id=\"viewer\"></canvas><p id=\"viewer-status\">loading the "
               "viewer…</p>"
            << "<p>Drag to turn, wheel to zoom, space to pause.</p></div>\n"
            << "<script type=\"application/octet-stream\" id=\"avatar-glb\">" << b.glb_base64
            << "</script>\n";
        break;
    }
  }
  if (viewer)
    out << "<script>" << kViewerGuard << "</script>\n<script src=\"report_assets/three.min.js\"></script>\n"
        << "<script src=\"report_assets/GLTFLoader.js\"></script>\n<script>" << kViewerScript
        << "</script>\n";
  out << "</body></html>\n";
  return out.str();
}

}  // namespace

ReportSummary write_report(const ReportRequest& request) {
  if (!fs::is_directory(request.dir))
    throw std::invalid_argument(request.dir.string() + ": not a folder (the demo folder to report on)");
  Document doc(request.dir);
  run_section(doc);
  subject_section(doc);
  avatar_section(doc, "avatar", "Avatar", kTrain);
  avatar_section(doc, "avatar_no_idn", "Avatar without the IDN", kTrainNoIdn);
  evaluation_section(doc);
  texture_section(doc);
  animation_section(doc, "animation", "Animation", "the avatar driven by a motion");
  // The demo also animates SMPL-X poses it made itself; a report of another folder may not have them.
  if (doc.has_file("animation_smplx/smplx_poses.json") || doc.has_file("timings.json"))
    animation_section(doc, "animation_smplx", "Animation on new SMPL-X poses",
                      "the avatar on SMPL-X poses the demo made (built-in sequence, another seed)");
  export_section(doc, request);

  // The checks at the top, so a reader sees first whether the run passed.
  if (!doc.summary.checks.empty()) {
    std::vector<std::vector<std::string>> rows;
    for (const ReportCheck& c : doc.summary.checks)
      rows.push_back(
          {c.name, fixed(c.value, 3), c.relation + " " + fixed(c.threshold, 3), c.pass ? "pass" : "FAIL"});
    std::vector<Block> top = {{Block::Heading, "Acceptance", {}, {}, {}, {}},
                              {Block::Table, {}, {"check", "value", "threshold", "result"}, rows, {}, {}}};
    doc.blocks.insert(doc.blocks.begin(), top.begin(), top.end());
  }
  doc.summary.markdown = request.dir / "report.md";
  doc.summary.html = request.dir / "report.html";
  write_file_atomically(doc.summary.markdown, to_markdown(doc));
  write_file_atomically(doc.summary.html, to_html(doc));
  return doc.summary;
}

}  // namespace ctrlavatar
