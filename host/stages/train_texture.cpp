#include "host/stages/train_texture.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <limits>
#include <set>
#include <sstream>

#include "geometry/avatar/avatar_folder.hpp"
#include "geometry/avatar/frame_posing.hpp"
#include "geometry/io/image_io.hpp"
#include "geometry/io/load_error.hpp"
#include "geometry/io/ply_io.hpp"
#include "geometry/mesh/mesh.hpp"
#include "geometry/mesh/nearest_point.hpp"
#include "host/base/atomic_file.hpp"
#include "host/base/host_info.hpp"
#include "host/base/sha256.hpp"
#include "render/color_field.hpp"
#include "render/color_field_fit.hpp"
#include "render/ground_truth.hpp"
#include "render/plot.hpp"
#include "render/rasterizer.hpp"
#include "render/texture_step.hpp"

namespace ctrlavatar::render {
namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;
using geometry::LoadError;

namespace {

// The shipped presets. paper: the reference's colour MLP (nn/configs/colour.json: 6 × 256, skip at
// 3), 800² views of ±1 m, 200 steps + 500 epochs, VGG when a weights file is named. cpu (measured
// on the demo subject, 120k vertices, 12 training frames; docs/performance.md "train-texture"):
// 128² views fitted to the subject, scale 0.02 (4 steps on frame 0, then 10 epochs: 124 steps), a
// 4 × 128 MLP without the skip (~4× cheaper than the reference's, for 0.4 dB), no VGG (no weights
// ship), and a warm start of 300 batches of 8192 vertices on the nearest scan colours (21 s; test
// PSNR 17.14 → 17.41 dB; 1000 batches: 17.33 dB). A step evaluates only the vertices its views see:
// 0.30 s/step, 85 s for the whole stage on 2 EPYC cores. 2.5× the steps (scale 0.05): 17.45 dB, 144 s.
constexpr const char* kCpuPreset = R"json({
  "name": "cpu",
  "resolution": 128,
  "half_window": 0.0,
  "scale": 0.02,
  "lr": 0.005,
  "vgg_weights": "",
  "checkpoint_every": 50,
  "log_every": 10,
  "seed": 42,
  "warm_start": {"steps": 300, "batch": 8192, "max_distance": 0.02},
  "network": {
    "input": 6, "output": 3, "hidden": 128, "layers": 4, "skip": [],
    "activation": {"type": "softplus", "beta": 100}, "output_activation": "sigmoid",
    "weight_norm": true, "init": "default",
    "encoding": {"type": "frequency", "frequencies": 10}
  }
}
)json";

constexpr const char* kPaperPreset = R"json({
  "name": "paper",
  "resolution": 800,
  "half_window": 1.0,
  "scale": 1.0,
  "lr": 0.005,
  "vgg_weights": "",
  "checkpoint_every": 500,
  "log_every": 50,
  "seed": 42,
  "network": {
    "input": 6, "output": 3, "hidden": 256, "layers": 6, "skip": [3],
    "activation": {"type": "softplus", "beta": 100}, "output_activation": "sigmoid",
    "weight_norm": true, "init": "default",
    "encoding": {"type": "frequency", "frequencies": 10}
  }
}
)json";

std::string checkpoint_name(size_t step) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "checkpoints/step-%07zu.ckpt", step);
  return buf;
}

std::string read_text(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw LoadError(file.string(), "file", "cannot be read");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

json parse_json(const std::string& text, const std::string& file) {
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    throw LoadError(file, "file", std::string("is not JSON: ") + e.what());
  }
}

// The views of one frame: fitted to the scan and the posed avatar together, so neither is cut off.
std::vector<Camera> frame_views(const geometry::TriangleMesh& scan, const std::vector<float>& posed,
                                const TexturePreset& p) {
  float lo[3], hi[3];
  geometry::bounds(scan, lo, hi);
  for (size_t i = 0; i < posed.size() / 3; ++i)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], posed[3 * i + size_t(a)]);
      hi[a] = std::max(hi[a], posed[3 * i + size_t(a)]);
    }
  return texture_views(lo, hi, p.resolution, p.half_window);
}

GroundTruth render_truth(ocl::Context& ctx, const geometry::TriangleMesh& scan,
                         const std::vector<Camera>& cameras) {
  if (!scan.texture_path.empty() && !scan.uvs.empty()) return render_scan_file_texture(ctx, scan, cameras);
  return render_scan(ctx, scan, cameras);
}

// Per-vertex colours of a scan in [0, 1] (V × 3): its vertex colours, else its texture at each
// vertex's uv (nearest texel). Throws naming the scan when it has neither.
std::vector<float> scan_vertex_colours(const geometry::TriangleMesh& scan, const std::string& name) {
  const size_t V = scan.vertex_count();
  std::vector<float> c(3 * V);
  if (scan.colors.size() == 3 * V) {
    for (size_t i = 0; i < 3 * V; ++i) c[i] = float(scan.colors[i]) / 255.0f;
    return c;
  }
  if (scan.texture_path.empty() || scan.uvs.size() != 2 * V)
    throw std::invalid_argument(name + ": the scan has neither vertex colours nor a texture with uvs");
  const geometry::RgbImage tex = geometry::read_rgb_image(scan.texture_path);
  for (size_t i = 0; i < V; ++i) {
    const double u = std::clamp(double(scan.uvs[2 * i]), 0.0, 1.0),
                 v = std::clamp(double(scan.uvs[2 * i + 1]), 0.0, 1.0);
    const int x = int(std::lround(u * (tex.width - 1))), y = int(std::lround((1.0 - v) * (tex.height - 1)));
    for (int k = 0; k < 3; ++k) c[3 * i + size_t(k)] = float(tex.at(x, y, k)) / 255.0f;
  }
  return c;
}

// Each posed vertex's nearest scan vertex: its colour (V × 3) and squared distance (V). The warm
// start's targets and the nearest-scan baseline both come from here.
struct NearestScanColours {
  std::vector<float> colours, distance2;
};
NearestScanColours nearest_scan_colours(ocl::Context& ctx, const std::vector<float>& posed,
                                        const geometry::TriangleMesh& scan, const std::string& name) {
  const geometry::NearestResult near = geometry::nearest_points(ctx, posed, scan.positions);
  const std::vector<float> scan_colours = scan_vertex_colours(scan, name);
  NearestScanColours out;
  out.colours.resize(posed.size());
  for (size_t i = 0; i < near.index.size(); ++i)
    for (int k = 0; k < 3; ++k)
      out.colours[3 * i + size_t(k)] = scan_colours[3 * size_t(near.index[i]) + size_t(k)];
  out.distance2 = near.distance2;
  return out;
}

RasterImages render_colours(ocl::Context& ctx, const std::vector<float>& posed,
                            const std::vector<uint32_t>& triangles, const std::vector<float>& colours,
                            const std::vector<Camera>& cameras) {
  RasterMesh m;
  m.positions = posed;
  m.triangles = triangles;
  m.channels = 3;
  m.attributes = colours;
  Rasterizer raster(ctx);
  raster.set_mesh(m);
  return raster.render(cameras, {1.0f, 1.0f, 1.0f});
}

std::string fixed(double v, int digits) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}

}  // namespace

// ---- presets ----

json TexturePreset::to_json() const {
  json j = {{"name", name},
            {"resolution", resolution},
            {"half_window", half_window},
            {"scale", scale},
            {"lr", lr},
            {"vgg_weights", vgg_weights},
            {"checkpoint_every", checkpoint_every},
            {"log_every", log_every},
            {"seed", seed},
            {"network", network}};
  if (warm_start_steps > 0)
    j["warm_start"] = {
        {"steps", warm_start_steps}, {"batch", warm_start_batch}, {"max_distance", warm_start_max_distance}};
  return j;
}

TexturePreset TexturePreset::from_json(const json& j, const std::string& file) {
  if (!j.is_object()) throw LoadError(file, "file", "must be an object");
  const std::set<std::string> known{"name",        "resolution",       "half_window", "scale", "lr",
                                    "vgg_weights", "checkpoint_every", "log_every",   "seed",  "network"};
  for (const auto& [key, value] : j.items())
    if (!known.count(key) && key != "warm_start") throw LoadError(file, key, "unknown key");
  for (const auto& key : known)
    if (!j.contains(key)) throw LoadError(file, key, "missing");
  auto number = [&](const char* key, double lo, double hi) {
    const json& v = j.at(key);
    if (!v.is_number() || !(v.get<double>() >= lo && v.get<double>() <= hi))
      throw LoadError(file, key, "must be a number in [" + fixed(lo, 3) + ", " + fixed(hi, 3) + "]");
    return v.get<double>();
  };
  auto integer = [&](const char* key, double lo, double hi) {
    const double v = number(key, lo, hi);
    if (v != std::floor(v)) throw LoadError(file, key, "must be a whole number");
    return v;
  };
  TexturePreset p;
  if (!j.at("name").is_string()) throw LoadError(file, "name", "must be a string");
  p.name = j.at("name").get<std::string>();
  p.resolution = int(integer("resolution", 8, 4096));
  p.half_window = number("half_window", 0.0, 100.0);
  p.scale = number("scale", 1e-6, 100.0);
  p.lr = float(number("lr", 1e-9, 1.0));
  if (!j.at("vgg_weights").is_string())
    throw LoadError(file, "vgg_weights", "must be a string (empty: no perceptual term)");
  p.vgg_weights = j.at("vgg_weights").get<std::string>();
  p.checkpoint_every = size_t(integer("checkpoint_every", 1, 1e9));
  p.log_every = size_t(integer("log_every", 1, 1e9));
  p.seed = std::uint64_t(integer("seed", 0, 9007199254740992.0));
  p.network = j.at("network");
  if (j.contains("warm_start")) {
    const json& w = j.at("warm_start");
    const std::string where = "warm_start";
    if (!w.is_object()) throw LoadError(file, where, "must be an object {steps, batch, max_distance}");
    for (const auto& [key, value] : w.items())
      if (key != "steps" && key != "batch" && key != "max_distance")
        throw LoadError(file, where + "." + key, "unknown key");
    auto field = [&](const char* key, double lo, double hi, bool whole) {
      if (!w.contains(key)) throw LoadError(file, where + "." + key, "missing");
      const json& v = w.at(key);
      if (!v.is_number() || !(v.get<double>() >= lo && v.get<double>() <= hi))
        throw LoadError(file, where + "." + key,
                        "must be a number in [" + fixed(lo, 3) + ", " + fixed(hi, 3) + "]");
      if (whole && v.get<double>() != std::floor(v.get<double>()))
        throw LoadError(file, where + "." + key, "must be a whole number");
      return v.get<double>();
    };
    p.warm_start_steps = size_t(field("steps", 1, 1e7, true));
    p.warm_start_batch = size_t(field("batch", 1, 1e7, true));
    p.warm_start_max_distance = field("max_distance", 1e-6, 10.0, false);
  }
  try {
    ColourField::validate(nn::MlpConfig::from_json(p.network), file + ": network");
  } catch (const std::exception& e) {
    throw LoadError(file, "network", e.what());
  }
  return p;
}

std::string TexturePreset::hash() const { return to_hex(sha256(to_json().dump())); }

std::vector<std::string> texture_preset_names() { return {"cpu", "paper"}; }

std::string texture_preset_text(const std::string& name) {
  if (name == "cpu") return kCpuPreset;
  if (name == "paper") return kPaperPreset;
  throw std::invalid_argument("train-texture: no preset '" + name + "' (cpu, paper)");
}

TexturePreset texture_preset(const std::string& name) {
  const std::string where = "preset " + name;
  return TexturePreset::from_json(parse_json(texture_preset_text(name), where), where);
}

TexturePreset load_texture_preset(const fs::path& file) {
  return TexturePreset::from_json(parse_json(read_text(file), file.string()), file.string());
}

json ModeMetrics::to_json() const {
  json per = json::array();
  for (size_t i = 0; i < per_frame.size(); ++i) {
    json f = per_frame[i].to_json();
    f["frame"] = frames[i];
    per.push_back(std::move(f));
  }
  return {{"psnr", psnr}, {"ssim", ssim}, {"frames", per}};
}

// ---- the stage ----

TrainTextureReport train_texture(ocl::Context& ctx, const TrainTextureRequest& request,
                                 std::ostream& progress) {
  const auto run_start = Clock::now();
  const fs::path texture_dir = request.avatar / "texture";
  const fs::path run = request.lbs_only ? texture_dir / "lbs-only" : texture_dir;
  const fs::path manifest_file = run / "texture.json";
  const std::string mode = request.lbs_only ? "lbs-only" : "idn";

  // The settings: as trained when resuming, else the request's.
  json manifest;
  TexturePreset preset;
  if (request.resume) {
    manifest = parse_json(read_text(manifest_file), manifest_file.string());
    if (!manifest.contains("preset")) throw LoadError(manifest_file.string(), "preset", "missing");
    preset = TexturePreset::from_json(manifest["preset"], manifest_file.string() + ": preset");
  } else {
    if (fs::exists(manifest_file) && !request.force)
      throw std::runtime_error(
          run.string() + ": a texture run is already there (--resume continues it, --force replaces it)");
    preset = request.config.empty() ? texture_preset(request.preset) : load_texture_preset(request.config);
  }

  geometry::LoadedAvatar avatar = geometry::load_avatar(ctx, request.avatar, true);
  geometry::TrainingSubject subject = geometry::prepare_training_subject(request.dataset);
  if (subject.train.empty()) throw LoadError(request.dataset.string(), "frames", "no training frames");
  const geometry::TriangleMesh& canonical = avatar.canonical;
  const std::vector<float> normals = canonical_normals(canonical);

  geometry::AvatarPoser poser(ctx);
  const std::vector<size_t> schedule = texture_schedule(subject.train.size(), preset.scale);
  const size_t total = schedule.size();

  fs::create_directories(run / "checkpoints");
  std::ofstream log(run / "train.log", std::ios::app);
  auto say = [&](const std::string& line, bool also_progress) {
    log << line << "\n";
    log.flush();
    if (also_progress) progress << line << std::endl;
  };

  // The training frames: the canonical mesh posed to each, its views and the scan's renders.
  std::vector<TextureFrame> frames;
  const auto t_frames = Clock::now();
  // The warm start's targets (a fresh run with a warm start only): per canonical vertex, the colour
  // of the nearest scan vertex in the frame whose scan comes closest to it.
  const bool warm_start = !request.resume && preset.warm_start_steps > 0;
  const size_t V = canonical.vertex_count();
  std::vector<float> warm_targets, warm_distance2;
  if (warm_start) {
    warm_targets.assign(3 * V, 0.0f);
    warm_distance2.assign(V, std::numeric_limits<float>::infinity());
  }
  for (const auto& f : subject.train) {
    const geometry::TriangleMesh scan = geometry::read_training_scan(subject, f.scan);
    TextureFrame tf;
    tf.positions = geometry::pose_canonical_mesh(ctx, *avatar.model, poser, avatar.body, canonical.positions,
                                                 f.pose, request.lbs_only);
    tf.cameras = frame_views(scan, tf.positions, preset);
    tf.images = render_truth(ctx, scan, tf.cameras).images;
    tf.name = f.name;
    if (warm_start) {
      const NearestScanColours near = nearest_scan_colours(ctx, tf.positions, scan, f.scan.string());
      for (size_t i = 0; i < V; ++i)
        if (near.distance2[i] < warm_distance2[i]) {
          warm_distance2[i] = near.distance2[i];
          for (int k = 0; k < 3; ++k) warm_targets[3 * i + size_t(k)] = near.colours[3 * i + size_t(k)];
        }
    }
    frames.push_back(std::move(tf));
  }
  say("train-texture " + request.dataset.string() + " on " + request.avatar.string() + " (" + mode + "): " +
          std::to_string(frames.size()) + " training frames, " + std::to_string(canonical.vertex_count()) +
          " vertices, 4 views at " + std::to_string(preset.resolution) + "², prepared in " +
          fixed(std::chrono::duration<double>(Clock::now() - t_frames).count(), 1) + " s",
      true);

  ColourField field(ctx, nn::MlpConfig::from_json(preset.network));
  field.initialize(ctx, preset.seed);
  if (warm_start) {
    std::vector<std::uint8_t> has_target(V);
    const double max_d2 = preset.warm_start_max_distance * preset.warm_start_max_distance;
    for (size_t i = 0; i < V; ++i) has_target[i] = double(warm_distance2[i]) <= max_d2;
    VertexColourFitOptions fit;
    fit.steps = preset.warm_start_steps;
    fit.batch = preset.warm_start_batch;
    fit.lr = preset.lr;
    fit.seed = preset.seed;
    const VertexColourFitReport w =
        fit_vertex_colours(ctx, field, canonical.positions, normals, warm_targets, has_target, fit);
    say("warm start: the field fitted to the nearest scan colours of " + std::to_string(w.vertices) + " of " +
            std::to_string(V) + " vertices (within " + fixed(1000 * preset.warm_start_max_distance, 0) +
            " mm), " + std::to_string(w.steps) + " steps of " + std::to_string(fit.batch) + ": MSE " +
            fixed(w.first_mse, 4) + " -> " + fixed(w.last_mse, 4) + " in " + fixed(w.seconds, 1) + " s",
        true);
  }
  TextureStepOptions options;
  options.lr = preset.lr;
  options.vgg_weights = preset.vgg_weights;
  TextureStep stepper(ctx, field, canonical.positions, normals, canonical.triangles, options);
  say(stepper.perceptual_message(), true);

  size_t step = 0;
  if (request.resume) {
    const json& tr = manifest["training"];
    if (!tr.contains("checkpoint") || !tr["checkpoint"].is_string() ||
        tr["checkpoint"].get<std::string>().empty())
      throw LoadError(manifest_file.string(), "training.checkpoint", "no checkpoint to resume from");
    step = size_t(field.load(ctx, run / tr["checkpoint"].get<std::string>(), stepper.adam()));
    if (step != tr.value("steps_done", size_t(0)))
      throw LoadError(manifest_file.string(), "training.steps_done",
                      "says " + std::to_string(tr.value("steps_done", size_t(0))) +
                          ", the checkpoint is at step " + std::to_string(step));
    truncate_loss_log(run / "loss.jsonl", step);
    say("resuming at step " + std::to_string(step) + " of " + std::to_string(total), true);
  } else {
    if (request.force) {
      for (const char* name :
           {"texture.json", "loss.jsonl", "train.log", "metrics.json", "canonical_colors.ply"})
        fs::remove(run / name);
      fs::remove_all(run / "checkpoints");
      fs::remove_all(run / "renders");
      fs::create_directories(run / "checkpoints");
    }
    manifest = json::object();
    manifest["format"] = "ctrlavatar-texture";
    manifest["version"] = 1;
    manifest["subject"] = fs::absolute(request.dataset).lexically_normal().string();
    manifest["training"] = {{"steps_done", 0}, {"seconds", 0.0}, {"checkpoint", ""}};
    json names = json::array();
    for (const auto& f : subject.train) names.push_back(f.name);
    manifest["training"]["frames"] = names;
  }
  manifest.erase("edit");  // training again replaces an edit-texture state (texture/edit/ keeps its files)
  manifest["mode"] = mode;
  manifest["avatar_idn"] = avatar.manifest.idn;  // false (--no-idn geometry): both modes pose by LBS alone
  if (!avatar.manifest.idn)
    say("note: the avatar was trained without the IDN (--no-idn): every pose is LBS of x_o", true);
  manifest["preset"] = preset.to_json();
  manifest["preset_hash"] = preset.hash();
  manifest["perceptual"] = stepper.perceptual_message();
  manifest["training"]["steps"] = total;
  manifest["training"]["device"] = ctx.device().name;
  manifest["training"]["cpu"] = host_cpu_model();

  auto save = [&](size_t steps_done, double seconds) {
    const std::string name = checkpoint_name(steps_done);
    field.save(ctx, run / name, stepper.adam());
    const std::string previous = manifest["training"]["checkpoint"].get<std::string>();
    manifest["training"]["checkpoint"] = name;
    manifest["training"]["steps_done"] = steps_done;
    manifest["training"]["seconds"] = seconds;
    write_file_atomically(manifest_file, manifest.dump(2) + "\n");
    for (const auto& entry : fs::directory_iterator(run / "checkpoints")) {
      const std::string rel = "checkpoints/" + entry.path().filename().string();
      if (rel != name && rel != previous && entry.path().extension() == ".ckpt") fs::remove(entry.path());
    }
  };

  TrainTextureReport report;
  report.run_folder = run;
  report.steps = total;
  const double seconds_before = manifest["training"]["seconds"].get<double>();
  std::ofstream loss_log(run / "loss.jsonl", std::ios::app);
  if (step == 0) save(0, 0);
  const auto loop_start = Clock::now();
  double step_seconds = 0;
  while (step < total) {
    if (request.stop_after > 0 && report.steps_this_run >= request.stop_after) break;
    const TextureFrame& frame = frames[schedule[step]];
    if (request.inject_nan_at >= 0 && size_t(request.inject_nan_at) == step) {
      const float nan = std::nanf("");
      field.store().params().upload(ctx.queue(), &nan, 1, 0);
    }
    const auto t0 = Clock::now();
    TextureTerms terms;
    try {
      terms = stepper.step(ctx, frame);
    } catch (const NonFiniteTextureLoss& e) {
      const std::string what = "train-texture step " + std::to_string(step) + " (frame " + frame.name +
                               "): " + e.what() + "; the last good checkpoint is " +
                               manifest["training"]["checkpoint"].get<std::string>();
      say("stopped: " + what, false);
      throw NonFiniteTextureLoss(what);
    }
    const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
    step_seconds += dt;
    if (report.steps_this_run == 0) report.first_loss = terms.total;
    report.last_loss = terms.total;
    json line = {{"step", step},
                 {"frame", frame.name},
                 {"total", terms.total},
                 {"l1", terms.l1},
                 {"ssim", terms.ssim},
                 {"perceptual", terms.perceptual},
                 {"seconds", dt},
                 {"ms",
                  {{"upload", terms.ms.upload},
                   {"field_forward", terms.ms.field_forward},
                   {"raster", terms.ms.raster},
                   {"loss", terms.ms.loss},
                   {"raster_backward", terms.ms.raster_backward},
                   {"field_backward", terms.ms.field_backward},
                   {"adam", terms.ms.adam}}}};
    loss_log << line.dump() << "\n";
    loss_log.flush();
    ++step;
    ++report.steps_this_run;
    std::ostringstream status;
    status << "step " << step << "/" << total << "  loss " << std::setprecision(4) << terms.total << " (L1 "
           << terms.l1 << " SSIM " << terms.ssim << ")  " << std::fixed << std::setprecision(2) << dt
           << " s/step";
    if (request.terminal) progress << "\r" << status.str() << "\x1b[K" << std::flush;
    if (step % preset.log_every == 0 || step == total) say(status.str(), !request.terminal);
    if (step % preset.checkpoint_every == 0 || step == total)
      save(step, seconds_before + std::chrono::duration<double>(Clock::now() - loop_start).count());
  }
  if (request.terminal && report.steps_this_run > 0) progress << "\n";
  const double loop_seconds = std::chrono::duration<double>(Clock::now() - loop_start).count();
  if (manifest["training"]["steps_done"].get<size_t>() != step) save(step, seconds_before + loop_seconds);
  report.steps_done = step;
  report.complete = step >= total;
  report.seconds_per_step = report.steps_this_run > 0 ? step_seconds / double(report.steps_this_run) : 0;

  if (report.complete && request.finish) {
    // The result: the field evaluated once on the canonical mesh.
    const std::vector<float> colours = field.forward(ctx, canonical.positions, normals);
    const fs::path ply =
        request.lbs_only ? run / "canonical_colors.ply" : request.avatar / "canonical_colors.ply";
    write_canonical_colours(ply, canonical, normals, colours);
    say("wrote " + ply.string(), true);

    // Evaluation on the test frames (the training frames when there are none), posed WITH the IDN.
    const bool held_out = !subject.test.empty();
    const auto& eval = held_out ? subject.test : subject.train;
    ModeMetrics ours, nearest, grey;
    const std::vector<float> grey_colours(colours.size(), 0.5f);
    fs::create_directories(run / "renders");
    for (const auto& f : eval) {
      const geometry::TriangleMesh scan = geometry::read_training_scan(subject, f.scan);
      const std::vector<float> posed = geometry::pose_canonical_mesh(ctx, *avatar.model, poser, avatar.body,
                                                                     canonical.positions, f.pose, false);
      const auto cameras = frame_views(scan, posed, preset);
      const GroundTruth truth = render_truth(ctx, scan, cameras);

      // The baseline: the closest training frame's scan, nearest vertex to each posed canonical vertex.
      size_t best = 0;
      double best_d = std::numeric_limits<double>::infinity();
      for (size_t k = 0; k < subject.train.size(); ++k) {
        const double d = geometry::body_pose_distance(f.pose, subject.train[k].pose);
        if (d < best_d) best_d = d, best = k;
      }
      const geometry::TriangleMesh near_scan =
          geometry::read_training_scan(subject, subject.train[best].scan);
      const std::vector<float> near_posed = geometry::pose_canonical_mesh(
          ctx, *avatar.model, poser, avatar.body, canonical.positions, subject.train[best].pose, false);
      const std::vector<float> near_colours =
          nearest_scan_colours(ctx, near_posed, near_scan, subject.train[best].scan.string()).colours;

      struct Entry {
        ModeMetrics* m;
        const std::vector<float>* c;
      };
      for (const Entry& e :
           {Entry{&ours, &colours}, Entry{&nearest, &near_colours}, Entry{&grey, &grey_colours}}) {
        const RasterImages img = render_colours(ctx, posed, canonical.triangles, *e.c, cameras);
        e.m->frames.push_back(f.name);
        e.m->per_frame.push_back(
            appearance_metrics(ctx, cameras, img.image, img.ids, truth.images, truth.ids));
        if (e.m == &ours) {
          const size_t px = size_t(preset.resolution) * size_t(preset.resolution) * 3;
          for (size_t v = 0; v < cameras.size(); ++v)
            write_side_by_side(run / "renders" / (f.name + "_" + cameras[v].name + ".png"),
                               img.image.data() + v * px, truth.images.data() + v * px, preset.resolution,
                               preset.resolution);
        }
      }
      say("frame " + f.name + ": ours PSNR " + fixed(ours.per_frame.back().psnr, 2) + " dB SSIM " +
              fixed(ours.per_frame.back().ssim, 4) + "; nearest-scan baseline (from " +
              subject.train[best].name + ") " + fixed(nearest.per_frame.back().psnr, 2) + " dB " +
              fixed(nearest.per_frame.back().ssim, 4) + "; grey " + fixed(grey.per_frame.back().psnr, 2) +
              " dB",
          true);
    }
    for (ModeMetrics* m : {&ours, &nearest, &grey}) {
      for (const auto& a : m->per_frame) m->psnr += a.psnr, m->ssim += a.ssim;
      m->psnr /= double(std::max<size_t>(1, m->per_frame.size()));
      m->ssim /= double(std::max<size_t>(1, m->per_frame.size()));
    }
    // texture/metrics.json holds both training modes side by side: this run's key is replaced.
    const fs::path metrics_file = texture_dir / "metrics.json";
    json metrics = json::object();
    if (fs::exists(metrics_file)) {
      try {
        metrics = json::parse(read_text(metrics_file));
      } catch (const json::parse_error&) {
        metrics = json::object();
      }
      if (!metrics.is_object()) metrics = json::object();
    }
    metrics["format"] = "ctrlavatar-texture-metrics";
    metrics["frames"] = held_out ? "test" : "train (the subject has no test frames)";
    metrics["evaluation_posing"] = "IDN^-1 + LBS";
    metrics[request.lbs_only ? "ours_lbs_only" : "ours"] = ours.to_json();
    metrics[request.lbs_only ? "ours_lbs_only" : "ours"]["preset_hash"] = preset.hash();
    metrics["nearest_scan_baseline"] = nearest.to_json();
    metrics["grey"] = grey.to_json();
    write_file_atomically(metrics_file, metrics.dump(2) + "\n");
    manifest["results"] = {{"psnr", ours.psnr},
                           {"ssim", ours.ssim},
                           {"nearest_psnr", nearest.psnr},
                           {"nearest_ssim", nearest.ssim},
                           {"seconds_per_step", report.seconds_per_step}};
    write_file_atomically(manifest_file, manifest.dump(2) + "\n");
    report.ours = std::move(ours);
    report.nearest = std::move(nearest);
    report.grey = std::move(grey);
  }
  report.seconds = std::chrono::duration<double>(Clock::now() - run_start).count();
  std::ostringstream summary;
  summary << "train-texture (" << mode << "): " << report.steps_done << "/" << report.steps << " steps ("
          << report.steps_this_run << " this run), " << fixed(report.seconds_per_step, 2) << " s/step";
  if (report.ours)
    summary << "; test PSNR " << fixed(report.ours->psnr, 2) << " dB SSIM " << fixed(report.ours->ssim, 4)
            << " (nearest-scan baseline " << fixed(report.nearest->psnr, 2) << " dB "
            << fixed(report.nearest->ssim, 4) << ")";
  report.summary = summary.str();
  say(report.summary, false);
  return report;
}

// ---- shared with edit-texture ----

std::vector<float> canonical_normals(const geometry::TriangleMesh& canonical) {
  if (canonical.normals.size() == canonical.positions.size()) return canonical.normals;
  const size_t V = canonical.vertex_count(), T = canonical.triangle_count();
  geometry::Vertices P(long(V), 3);
  geometry::Triangles F(long(T), 3);
  for (size_t i = 0; i < V; ++i)
    for (int a = 0; a < 3; ++a) P(long(i), a) = canonical.positions[3 * i + size_t(a)];
  for (size_t t = 0; t < T; ++t)
    for (int a = 0; a < 3; ++a) F(long(t), a) = int32_t(canonical.triangles[3 * t + size_t(a)]);
  const auto N = geometry::vertex_normals(P, F);
  std::vector<float> normals(3 * V);
  for (size_t i = 0; i < V; ++i)
    for (int a = 0; a < 3; ++a) normals[3 * i + size_t(a)] = float(N(long(i), a));
  return normals;
}

void write_canonical_colours(const fs::path& ply, const geometry::TriangleMesh& canonical,
                             const std::vector<float>& normals, const std::vector<float>& colours) {
  geometry::TriangleMesh coloured = canonical;
  coloured.normals = normals;
  coloured.colors.resize(colours.size());
  for (size_t i = 0; i < colours.size(); ++i)
    coloured.colors[i] = std::uint8_t(std::lround(std::clamp(colours[i], 0.0f, 1.0f) * 255.0f));
  geometry::write_ply(ply, coloured);
}

TextureRun load_texture_run(const fs::path& avatar) {
  TextureRun r;
  r.manifest_file = avatar / "texture" / "texture.json";
  if (!fs::exists(r.manifest_file))
    throw LoadError(r.manifest_file.string(), "file",
                    "missing (train the texture first: ctrlavatar train-texture)");
  r.manifest = parse_json(read_text(r.manifest_file), r.manifest_file.string());
  if (!r.manifest.is_object() || !r.manifest.contains("preset"))
    throw LoadError(r.manifest_file.string(), "preset", "missing");
  r.preset = TexturePreset::from_json(r.manifest["preset"], r.manifest_file.string() + ": preset");
  const json& tr = r.manifest.value("training", json::object());
  if (!tr.is_object() || !tr.contains("checkpoint") || !tr["checkpoint"].is_string() ||
      tr["checkpoint"].get<std::string>().empty())
    throw LoadError(r.manifest_file.string(), "training.checkpoint", "no checkpoint");
  if (tr.value("steps_done", size_t(0)) < tr.value("steps", size_t(0)))
    throw LoadError(r.manifest_file.string(), "training.steps_done",
                    "the texture run is not complete (train-texture --resume)");
  std::string rel = tr["checkpoint"].get<std::string>();
  if (r.manifest.contains("edit")) {
    const json& e = r.manifest["edit"];
    if (!e.is_object() || !e.contains("checkpoint") || !e["checkpoint"].is_string())
      throw LoadError(r.manifest_file.string(), "edit.checkpoint", "must be a string");
    rel = e["checkpoint"].get<std::string>();
  }
  r.checkpoint = avatar / "texture" / rel;
  if (!fs::exists(r.checkpoint))
    throw LoadError(r.manifest_file.string(), "checkpoint",
                    "names " + r.checkpoint.string() + ", which is missing");
  return r;
}

}  // namespace ctrlavatar::render
