#include "host/stages/train_geometry.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <map>
#include <random>
#include <sstream>

#include "geometry/avatar/avatar_folder.hpp"
#include "geometry/avatar/body_prior.hpp"
#include "geometry/avatar/canonical_checks.hpp"
#include "geometry/avatar/geometry_step.hpp"
#include "geometry/avatar/occupancy_accuracy.hpp"
#include "geometry/deform/canonical_pose.hpp"
#include "geometry/io/load_error.hpp"
#include "geometry/mesh/metrics.hpp"
#include "host/base/atomic_file.hpp"
#include "host/base/host_info.hpp"
#include "nn/checkpoint.hpp"
#include "render/plot.hpp"

namespace ctrlavatar::geometry {
namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

std::string checkpoint_name(size_t step) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "checkpoints/step-%07zu.ckpt", step);
  return buf;
}

std::string duration_text(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const long s = long(seconds + 0.5);
  char buf[32];
  if (s >= 3600)
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", s / 3600, (s / 60) % 60);
  else if (s >= 60)
    std::snprintf(buf, sizeof buf, "%ldm%02lds", s / 60, s % 60);
  else
    std::snprintf(buf, sizeof buf, "%lds", s);
  return buf;
}

json terms_json(const LossTerms& t) {
  return {{"total", t.total()}, {"occupancy", t.occupancy}, {"normal", t.normal},
          {"bone", t.bone},     {"joint", t.joint},         {"surface", t.surface}};
}

std::string frame_key(size_t frame, size_t pool) {
  return std::to_string(frame) + "/" + std::to_string(pool);
}

}  // namespace

TrainGeometryReport train_geometry(ocl::Context& ctx, const TrainGeometryRequest& request,
                                   std::ostream& progress) {
  const auto run_start = Clock::now();
  const fs::path out = request.out;
  const fs::path manifest_file = out / kAvatarManifest;

  // The settings: the preset as trained when resuming, else the request's.
  AvatarManifest manifest;
  GeometryPreset preset;
  if (request.resume) {
    manifest = read_avatar_manifest(out);
    preset = manifest.preset;
  } else {
    if (fs::exists(manifest_file) && !request.force)
      throw std::runtime_error(out.string() +
                               ": an avatar is already there (--resume continues it, --force replaces it)");
    preset = request.config.empty() ? geometry_preset(request.preset) : load_geometry_preset(request.config);
  }
  if (request.steps) preset.steps = *request.steps;
  if (preset.steps == 0) throw std::invalid_argument("train-geometry: the step count must be at least 1");

  TrainingSubject subject = prepare_training_subject(request.dataset);
  const CanonicalBody& body = subject.body;
  const nn::KinematicTree tree = body.tree();
  const bool idn = request.resume ? manifest.idn : request.idn;
  const AvatarConfig config = preset.avatar_config(tree, idn);
  const json checkpoint_config = avatar_checkpoint_config(config);
  const std::uint64_t seed = request.resume ? manifest.training.seed : request.seed;

  AvatarModel model(ctx, config, tree);
  model.initialize(ctx, seed);
  nn::AdamOptions adam_options;
  adam_options.lr = preset.lr;
  adam_options.clip_norm = preset.clip;
  GeometryStep step_runner(ctx, model, preset.weights, adam_options, preset.broyden);

  size_t step = 0;
  if (request.resume) {
    if (manifest.training.checkpoint.empty())
      throw LoadError(manifest_file.string(), "training.checkpoint", "no checkpoint to resume from");
    if (manifest.subject != fs::absolute(request.dataset).lexically_normal().string())
      progress << "note: resuming an avatar trained from " << manifest.subject << " on "
               << request.dataset.string() << "\n";
    step = size_t(nn::load_checkpoint(ctx, out / manifest.training.checkpoint, model.store(),
                                      step_runner.adam(), checkpoint_config));
    if (step != manifest.training.steps_done)
      throw LoadError(manifest_file.string(), "training.steps_done",
                      "says " + std::to_string(manifest.training.steps_done) +
                          ", the checkpoint is at step " + std::to_string(step));
    render::truncate_loss_log(out / "loss.jsonl", step);
    progress << "resuming at step " << step << " of " << preset.steps << " from "
             << manifest.training.checkpoint << "\n";
  } else {
    if (fs::exists(out) && request.force) {
      for (const char* name : {kAvatarManifest, "loss.jsonl", "loss.png", "train.log", "canonical.ply"})
        fs::remove(out / name);
      fs::remove_all(out / "checkpoints");
    }
    fs::create_directories(out / "checkpoints");
    manifest = AvatarManifest{};
    manifest.name = fs::absolute(request.dataset).lexically_normal().filename().string();
    if (manifest.name.empty())
      manifest.name = fs::absolute(request.dataset).lexically_normal().parent_path().filename().string();
    manifest.subject = fs::absolute(request.dataset).lexically_normal().string();
    manifest.body_type = subject.subject.body.type;
    // The avatar stands alone: a copy of the body file (and a rig's joint map).
    auto copy_in = [&](const fs::path& src, const std::string& name) {
      fs::create_directories(out / "models");
      std::ifstream in(src, std::ios::binary);
      if (!in) throw std::runtime_error(src.string() + ": cannot be read to copy into the avatar");
      std::stringstream bytes;
      bytes << in.rdbuf();
      write_file_atomically(out / "models" / name, bytes.str());
      return "models/" + name;
    };
    if (manifest.body_type != "builtin") {
      const fs::path src =
          body.body.file.empty() ? request.dataset / subject.subject.body.path : body.body.file;
      manifest.body_path = copy_in(src, src.filename().string());
    }
    if (manifest.body_type == "gltf")
      manifest.body_joint_map =
          copy_in(body.body.joint_map_file, fs::path(manifest.body_path).stem().string() + ".joints.json");
    manifest.betas = body.betas;
    manifest.flat_hand_mean = body.pose_options.flat_hand_mean;
    for (const auto& j : body.shaped.joints) {
      manifest.joint_names.push_back(j.name);
      manifest.parents.push_back(j.parent);
    }
    manifest.canonical_axis_angles = smplx_canonical_axis_angles();
    manifest.idn = idn;
    float lower[3], upper[3];
    body.canonical_box(preset.extraction.padding, lower, upper);
    for (int a = 0; a < 3; ++a) {
      manifest.box_lower[size_t(a)] = lower[a];
      manifest.box_upper[size_t(a)] = upper[a];
    }
    manifest.training.seed = seed;
    for (const auto& f : subject.train) manifest.training.frames.push_back(f.name);
  }
  manifest.preset = preset;
  manifest.preset_hash = preset.hash();
  manifest.training.steps = preset.steps;
  manifest.training.device = ctx.device().name;
  manifest.training.cpu = host_cpu_model();
  fs::create_directories(out / "checkpoints");

  std::ofstream log(out / "train.log", std::ios::app);
  std::ofstream loss_log(out / "loss.jsonl", std::ios::app);
  auto say = [&](const std::string& line) {
    log << line << "\n";
    log.flush();
  };
  say("train-geometry " + request.dataset.string() + " preset " + preset.name + " (" +
      manifest.preset_hash.substr(0, 12) + ") steps " + std::to_string(preset.steps) +
      (idn ? "" : " --no-idn") + " on " + manifest.training.device);

  // Frames are built on first use and kept: (frame, pool) → samples.
  std::map<std::string, GeometryFrame> frames;
  SampleCache cache(SampleCache::default_directory());
  auto frame_for = [&](size_t s) -> const GeometryFrame& {
    const size_t F = subject.train.size();
    const size_t fi = s % F, pool = (s / F) % preset.pools;
    const std::string key = frame_key(fi, pool);
    auto it = frames.find(key);
    if (it != frames.end()) return it->second;
    SamplingSettings sampling = preset.sampling;
    sampling.seed = seed + pool;
    FrameBuildReport built;
    const auto t0 = Clock::now();
    GeometryFrame f =
        make_geometry_frame(ctx, subject, subject.train[fi], fi, sampling, preset.frame, cache, &built);
    const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
    std::ostringstream line;
    line << "frame " << subject.train[fi].name << " pool " << pool << ": " << built.occupancy
         << " occupancy, " << built.normal << " normal, " << built.bone << " bone, " << built.joint
         << " joint, " << built.surface << " surface points ("
         << (built.sample_cache_hit ? "cached" : "sampled") << ", " << std::fixed << std::setprecision(2)
         << dt << " s)";
    say(line.str());
    if (!request.terminal) progress << line.str() << std::endl;
    return frames.emplace(key, std::move(f)).first->second;
  };

  auto save = [&](size_t steps_done, double seconds_so_far) {
    const std::string name = checkpoint_name(steps_done);
    nn::save_checkpoint(ctx, out / name, model.store(), step_runner.adam(), checkpoint_config);
    const std::string previous = manifest.training.checkpoint;
    manifest.training.checkpoint = name;
    manifest.training.steps_done = steps_done;
    manifest.training.seconds = seconds_so_far;
    write_avatar_manifest(out, manifest);
    // Keep the last two: the one named and the one before it.
    for (const auto& entry : fs::directory_iterator(out / "checkpoints")) {
      const std::string rel = "checkpoints/" + entry.path().filename().string();
      if (rel != name && rel != previous && entry.path().extension() == ".ckpt") fs::remove(entry.path());
    }
  };

  TrainGeometryReport report;
  report.steps = preset.steps;
  const double seconds_before = manifest.training.seconds;
  double train_seconds = 0;
  size_t points_this_run = 0;
  const auto loop_start = Clock::now();
  if (step == 0 && !request.resume) {
    if (preset.prior.occupancy_steps > 0 || preset.prior.skinning_steps > 0) {
      GridBox box;
      box.lower = Eigen::Vector3d(manifest.box_lower[0], manifest.box_lower[1], manifest.box_lower[2]);
      box.upper = Eigen::Vector3d(manifest.box_upper[0], manifest.box_upper[1], manifest.box_upper[2]);
      const BodyPriorReport prior = fit_body_prior(ctx, model, body, box, preset.prior, seed);
      std::ostringstream line;
      line << "body prior: occupancy " << preset.prior.occupancy_steps << " steps (accuracy "
           << std::setprecision(4) << prior.occupancy_accuracy << "), skinning "
           << preset.prior.skinning_steps << " steps (MSE " << prior.skinning_first << " → "
           << prior.skinning_last << "), " << std::fixed << std::setprecision(1) << prior.seconds << " s";
      say(line.str());
      progress << line.str() << std::endl;
      manifest.results["prior"] = {{"occupancy_accuracy", prior.occupancy_accuracy},
                                   {"skinning_mse", prior.skinning_last},
                                   {"seconds", prior.seconds}};
    }
    save(0, 0);
  }
  while (step < preset.steps) {
    if (request.stop_after > 0 && report.steps_this_run >= request.stop_after) break;
    const GeometryFrame& full = frame_for(step);
    const GeometryFrame f = occupancy_subset(full, preset.points_per_step, seed, step);
    if (request.inject_nan_at >= 0 && size_t(request.inject_nan_at) == step) {
      const float nan = std::nanf("");
      model.store().params().upload(ctx.queue(), &nan, 1, 0);
    }
    step_runner.adam().set_group_lr(0, preset.lr_at(step));
    const auto t0 = Clock::now();
    LossTerms terms;
    try {
      terms = step_runner.step(ctx, f);
    } catch (const NonFiniteLoss& e) {
      const std::string what = "step " + std::to_string(step) + " (frame " +
                               subject.train[step % subject.train.size()].name + "): " + e.what() +
                               "; the last good checkpoint is " + manifest.training.checkpoint + " (step " +
                               std::to_string(manifest.training.steps_done) + ")";
      say("stopped: " + what);
      throw NonFiniteLoss(what);
    }
    const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
    train_seconds += dt;
    ++step;
    ++report.steps_this_run;
    points_this_run += f.x_d.size() / 3;
    manifest.training.points_seen += f.x_d.size() / 3;
    report.last = terms;

    json line = terms_json(terms);
    line["step"] = step - 1;
    line["frame"] = subject.train[(step - 1) % subject.train.size()].name;
    line["timing"] = {{"seconds", dt}};  // nested: the plot draws the top-level numbers only
    loss_log << line.dump() << "\n";
    loss_log.flush();

    const double rate = double(points_this_run) / std::max(train_seconds, 1e-9);
    // The steps' own time (the prior and the first use of each sample pool happen once, early: counted
    // in, they made the first ETAs twice too long).
    const double per_step = train_seconds / double(report.steps_this_run);
    const size_t left = preset.steps - step;
    std::ostringstream status;
    status << "step " << step << "/" << preset.steps << "  loss " << std::setprecision(4) << terms.total()
           << " (occ " << terms.occupancy << " normal " << terms.normal << " bone " << terms.bone << " joint "
           << terms.joint << " surface " << terms.surface << ")  " << std::fixed << std::setprecision(0)
           << rate << " points/s  ETA " << duration_text(per_step * double(left));
    if (request.terminal) progress << "\r" << status.str() << "\x1b[K" << std::flush;
    if (step % preset.log_every == 0 || step == preset.steps) {
      say(status.str());
      if (!request.terminal) progress << status.str() << std::endl;
    }
    if (step % preset.checkpoint_every == 0 || step == preset.steps)
      save(step, seconds_before + std::chrono::duration<double>(Clock::now() - loop_start).count());
  }
  if (request.terminal && report.steps_this_run > 0) progress << "\n";
  const double loop_seconds = std::chrono::duration<double>(Clock::now() - loop_start).count();
  if (manifest.training.steps_done != step) save(step, seconds_before + loop_seconds);
  report.steps_done = step;
  report.complete = step >= preset.steps;
  report.points_per_second = train_seconds > 0 ? double(points_this_run) / train_seconds : 0;

  if (request.finish && fs::exists(out / "loss.jsonl")) {
    loss_log.close();
    try {
      render::write_loss_plot_png(out / "loss.jsonl", out / "loss.png",
                                  "geometry stage: " + manifest.name + " (" + preset.name + ")");
    } catch (const std::exception& e) {
      say(std::string("loss.png not drawn: ") + e.what());
    }
  }
  if (report.complete && request.finish) {
    // The canonical mesh: the occupancy field's surface in canonical (x_o) space.
    ExtractRequest er;
    er.out = out / "canonical.ply";
    er.resolution = preset.extraction.resolution;
    er.base_resolution = preset.extraction.base_resolution;
    er.decimate_to = preset.extraction.decimate_to;
    try {
      TriangleMesh canonical;
      report.extraction =
          extract_avatar_mesh(ctx, model.occupancy(), subject.body, manifest, er, progress, &canonical);
      manifest.canonical_mesh = "canonical.ply";
      manifest.results["extraction"] = {{"vertices", report.extraction->vertices},
                                        {"triangles", report.extraction->triangles},
                                        {"components", report.extraction->components},
                                        {"area_discarded", report.extraction->area_discarded},
                                        {"area", report.extraction->area},
                                        {"seconds", report.extraction->seconds}};
      say("canonical mesh: " + report.extraction->summary);
      const CanonicalChecks checks =
          check_canonical_mesh(mesh_vertices(canonical), mesh_triangles(canonical), subject.body,
                               report.extraction->area, report.extraction->area_discarded);
      manifest.results["canonical_checks"] = checks.to_json();
      say("canonical mesh checks: " + canonical_checks_summary(checks));
    } catch (const std::runtime_error& e) {
      say(std::string("extraction failed: ") + e.what());
      manifest.results["extraction"] = {{"error", e.what()}};
      write_avatar_manifest(out, manifest);
      throw;
    }
    // Held-out accuracy: the test frames (the training frames when there are none).
    const auto& held = subject.test.empty() ? subject.train : subject.test;
    AccuracyOptions ao;
    ao.broyden = preset.broyden;
    const OccupancyAccuracy acc = occupancy_accuracy(ctx, model, subject, held, ao);
    report.accuracy = acc.balanced;
    report.accuracy_points = acc.inside + acc.outside;
    manifest.results["accuracy"] = {{"balanced", acc.balanced},
                                    {"inside_rate", acc.inside_rate},
                                    {"outside_rate", acc.outside_rate},
                                    {"inside", acc.inside},
                                    {"outside", acc.outside},
                                    {"no_root", acc.no_root},
                                    {"band_m", ao.band},
                                    {"frames", subject.test.empty() ? "train" : "test"}};
    std::ostringstream line;
    line << "held-out accuracy (balanced, within " << ao.band * 100
         << " cm of the scans): " << std::setprecision(4) << acc.balanced << " (inside " << acc.inside_rate
         << " of " << acc.inside << ", outside " << acc.outside_rate << " of " << acc.outside << ")";
    say(line.str());
    progress << line.str() << "\n";
    write_avatar_manifest(out, manifest);
  }
  report.seconds = std::chrono::duration<double>(Clock::now() - run_start).count();
  std::ostringstream summary;
  summary << report.steps_done << "/" << report.steps << " steps (" << report.steps_this_run
          << " this run) in " << duration_text(loop_seconds) << ", " << std::fixed << std::setprecision(0)
          << report.points_per_second << " points/s";
  if (report.accuracy) summary << ", held-out accuracy " << std::setprecision(3) << *report.accuracy;
  report.summary = summary.str();
  say(report.summary);
  return report;
}

}  // namespace ctrlavatar::geometry
