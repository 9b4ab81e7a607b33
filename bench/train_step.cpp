// One geometry training step (geometry/avatar/geometry_step.hpp: the five losses through Broyden
// roots, the gradient check, Adam) split by where its time goes, for the shipped `cpu` and `paper`
// presets, on a subject synthesized here (synth, 4 frames; --quick: 2 frames, 200 points per step).
//
// Time is the device time of every launch, booked by phase (host/ocl/kernel_profile.hpp) and
// summed over the measured steps; "host and launches" is the step's wall time minus its device
// time (the host's work between launches: sample subsets, uploads, read-backs, launch overhead).
// Two splits of the same time:
//   by stage   Broyden (root finding through the skinning MLP), root scores (the occupancy of every
//              valid root), chosen roots (the forward at the chosen root), occupancy backward,
//              implicit gradient, the bone / joint / surface losses, the gradient check, Adam;
//   by network the skinning field, the IDN (f_cond, fusion, f_delta) and the occupancy field, forward
//              and backward wherever they run, and the rest (deformer, losses, optimizer kernels).
// Network rows carry their FLOPs (nn/profile.hpp: 2·in·out per Linear per row, the GEMMs only) and
// are compared with the FMA peak of the same run (bench_roofline.cl fma_peak, float16 vectors).
// The goal (issue 16): the networks take >= 70% of the step. `paper` runs its networks and Broyden
// settings on a tenth of its 22,800 points per step (the step's cost is linear in the points), so
// that one step takes seconds, not minutes, on a CPU; the row says so.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <sstream>

#include <unistd.h>

#include "bench/harness.hpp"
#include "geometry/avatar/body_prior.hpp"
#include "geometry/avatar/geometry_preset.hpp"
#include "geometry/avatar/geometry_step.hpp"
#include "geometry/deform/skinning_grid.hpp"
#include "host/ocl/kernel.hpp"
#include "host/ocl/kernel_profile.hpp"
#include "host/stages/synth.hpp"
#include "nn/profile.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

// The stage a launch belongs to: the first phase below the loss term, or the term itself.
std::string stage_of(const std::string& phase) {
  if (phase.empty()) return "unphased";
  const auto slash = phase.find('/');
  const std::string top = phase.substr(0, slash);
  if (top == "gradient check") return phase.find("adam") != std::string::npos ? "adam" : "gradient check";
  if (top == "occupancy loss" || top == "normal loss") {
    if (slash == std::string::npos) return "loss kernels";
    const std::string sub = phase.substr(slash + 1, phase.find('/', slash + 1) - slash - 1);
    return sub;  // broyden, root scores, chosen roots, occupancy backward, implicit gradient, or a field
  }
  return top;
}

// The network a launch belongs to (the innermost network phase), or "other".
std::string network_of(const std::string& phase) {
  // The innermost: the one that stands last in the path.
  std::string best = "other";
  size_t at = 0;
  for (const char* n : {SkinningField::kProfilePhase, AvatarModel::kIdnPhase, AvatarModel::kOccupancyPhase}) {
    const size_t p = phase.rfind(n);
    if (p != std::string::npos && (best == "other" || p > at)) best = n, at = p;
  }
  return best;
}

struct StepSplit {
  double wall_ms = 0, device_ms = 0, points = 0;
  std::map<std::string, double> stage_ms, network_ms, network_flops;
  int steps = 0;
  bool finite = true;
};

StepSplit measure(ocl::Context& ctx, const TrainingSubject& subject, GeometryPreset preset,
                  size_t points_per_step, bool quick, int warmup, int steps, std::ostream& log,
                  double* grid_refresh_ms = nullptr) {
  const nn::KinematicTree tree = subject.body.tree();
  AvatarModel model(ctx, preset.avatar_config(tree, true), tree);
  model.initialize(ctx, 42);
  if (preset.prior.occupancy_steps + preset.prior.skinning_steps > 0) {
    if (quick)
      preset.prior.occupancy_steps = std::min<size_t>(preset.prior.occupancy_steps, 20),
      preset.prior.skinning_steps = std::min<size_t>(preset.prior.skinning_steps, 20);
    float lower[3], upper[3];
    subject.body.canonical_box(preset.extraction.padding, lower, upper);
    GridBox box;
    box.lower = Eigen::Vector3d(lower[0], lower[1], lower[2]);
    box.upper = Eigen::Vector3d(upper[0], upper[1], upper[2]);
    fit_body_prior(ctx, model, subject.body, box, preset.prior, 42);
  }
  nn::AdamOptions adam;
  adam.lr = preset.lr;
  adam.clip_norm = preset.clip;
  GeometryStep runner(ctx, model, preset.weights, adam, preset.broyden);
  SampleCache cache(SampleCache::default_directory());
  SamplingSettings sampling = preset.sampling;
  sampling.seed = 42;
  std::vector<GeometryFrame> frames;
  for (size_t f = 0; f < subject.train.size(); ++f)
    frames.push_back(make_geometry_frame(ctx, subject, subject.train[f], f, sampling, preset.frame, cache));

  auto& profile = ocl::KernelProfile::global();
  StepSplit split;
  for (int s = 0; s < warmup + steps; ++s) {
    const GeometryFrame f =
        occupancy_subset(frames[size_t(s) % frames.size()], points_per_step, 42, size_t(s));
    const bool measured = s >= warmup;
    if (measured) {
      ctx.queue().finish();
      profile.enable(true);
      profile.clear();
      nn::profile::enable(true);
      nn::profile::take();
    }
    runner.adam().set_group_lr(0, preset.lr_at(size_t(s) + 10));
    const auto t0 = Clock::now();
    const LossTerms t = runner.step(ctx, f);
    ctx.queue().finish();
    const double wall = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    split.finite = split.finite && std::isfinite(t.occupancy + t.normal + t.bone + t.joint + t.surface);
    if (!measured) continue;
    split.wall_ms += wall;
    split.points += double(f.x_d.size() / 3);
    ++split.steps;
    for (const auto& r : profile.rows(true)) {
      split.device_ms += r.ms;
      split.stage_ms[stage_of(r.phase)] += r.ms;
      split.network_ms[network_of(r.phase)] += r.ms;
    }
    for (const auto& r : nn::profile::take()) split.network_flops[network_of(r.phase)] += r.flops;
    profile.enable(false);
    nn::profile::enable(false);
    log << "  step " << s << ": " << wall << " ms wall, loss "
        << t.occupancy + t.normal + t.bone + t.joint + t.surface << "\n";
  }
  if (grid_refresh_ms) {
    // The Fast-SNARF alternative to Broyden through the MLP: the skinning field sampled on the
    // reference's 64 x 64 x 16 grid each step and its gradient taken back to the MLP.
    float lower[3], upper[3];
    subject.body.canonical_box(0.0f, lower, upper);
    SkinningGrid grid(ctx,
                      GridSpec::around(Eigen::Vector3d(lower[0], lower[1], lower[2]),
                                       Eigen::Vector3d(upper[0], upper[1], upper[2])),
                      tree.joints());
    std::vector<float> g(grid.spec().nodes() * tree.joints());
    for (size_t i = 0; i < g.size(); ++i) g[i] = float((i * 2654435761u) % 1000) * 1e-6f - 5e-4f;
    ocl::Buffer<float> grad(ctx, g, "bench grid dL/dW");
    auto refresh = [&] {
      grid.set_weights_from_field(model.skinning());
      grid.field_backward(model.skinning(), grad);
      ctx.queue().finish();
    };
    refresh();
    *grid_refresh_ms = bench::median_host_ms(refresh, 0, quick ? 1 : 3);
  }
  return split;
}

}  // namespace

int main(int argc, char** argv) {
  const auto opt =
      bench::parse_options(argc, argv,
                           "bench_train_step: one geometry training step split by stage and network, "
                           "cpu and paper presets, beside the FMA peak");
  try {
    auto ctx = ocl::Context::create(opt.device);
    bench::Report report("bench_train_step", ctx->device());

    const double peak = bench::add_fma_peak(*ctx, opt, report);

    // ---- the subject ----
    const fs::path dir =
        fs::temp_directory_path() / ("ctrlavatar-bench-train-step-" + std::to_string(::getpid()));
    SynthRequest sr;
    sr.frames = opt.quick ? 2 : 4;
    sr.seed = 5;
    sr.out = dir / "subject";
    sr.overwrite = true;
    std::ostringstream synth_log;
    synthesize(sr, ctx.get(), synth_log);
    const TrainingSubject subject = prepare_training_subject(sr.out);

    bool ok = true;
    for (const std::string name : {"cpu", "paper"}) {
      const GeometryPreset preset = geometry_preset(name);
      const bool paper = name == "paper";
      // paper: 22,800 points per step (4 frames of 5,700; REFERENCE.md), a tenth of them here.
      const size_t points = opt.quick ? (paper ? 100 : 200) : paper ? 2280 : preset.points_per_step;
      const int warmup = opt.quick ? 1 : paper ? 1 : 3, steps = opt.quick ? 1 : paper ? 1 : 10;
      std::cout << "preset " << name << ": " << points << " points per step, " << steps
                << " measured steps\n";
      double grid_ms = 0;
      const StepSplit sp = measure(*ctx, subject, preset, points, opt.quick, warmup, steps, std::cout,
                                   paper ? nullptr : &grid_ms);
      const double per = 1.0 / std::max(sp.steps, 1);
      const std::string& tag = name;
      const std::string size = std::to_string(points) + " points" + (paper ? " (a tenth of paper's)" : "");
      auto pct = [&](double ms) {
        char b[32];
        std::snprintf(b, sizeof b, "%.1f%%", 100.0 * ms / std::max(sp.wall_ms, 1e-9));
        return std::string(b);
      };
      bench::Row whole{tag + ": step (wall)", size, "device", 0, 0, sp.wall_ms * per, "", 0, sp.finite};
      report.add(whole);
      bench::Row rate{
          tag + ": points/s",
          size + ", " + std::to_string(int(sp.points * 1000.0 / std::max(sp.wall_ms, 1e-9))) + " points/s",
          "device",
          0,
          0,
          sp.wall_ms * per,
          "",
          0,
          sp.finite};
      report.add(rate);
      for (const auto& [stage, ms] : sp.stage_ms)
        report.add(
            {tag + ": " + stage, pct(ms) + " of the step", "device", 0, 0, ms * per, "", 0, sp.finite});
      report.add({tag + ": host+launches", pct(sp.wall_ms - sp.device_ms) + " of the step", "host", 0, 0,
                  (sp.wall_ms - sp.device_ms) * per, "", 0, sp.finite});
      double network_ms = 0;
      for (const auto& [net, ms] : sp.network_ms) {
        const bool is_net = net != "other";
        if (is_net) network_ms += ms;
        const double flops = is_net ? sp.network_flops.at(net) : 0.0;
        report.add({tag + " net: " + net, pct(ms) + " of the step", "device", flops * per, 0, ms * per,
                    is_net ? "fma float16 (peak)" : "", is_net ? peak : 0, sp.finite});
      }
      if (!paper)
        report.add({tag + ": grid refresh",
                    "64x64x16 nodes, field fwd+bwd, " + pct(grid_ms * sp.steps) + " of a step", "host", 0, 0,
                    grid_ms, "", 0, grid_ms > 0});
      const double fraction = network_ms / std::max(sp.wall_ms, 1e-9);
      std::printf("%s: %.1f ms per step, device %.1f ms, networks %.1f%% of the step (goal >= 70%%)\n",
                  name.c_str(), sp.wall_ms * per, sp.device_ms * per, 100.0 * fraction);
      // What --quick checks: the losses stayed finite, every launch was booked to a phase of the
      // step, and the device time fits inside the wall time (an in-order queue runs one at a time).
      const bool checks = sp.finite && sp.stage_ms.count("unphased") == 0 &&
                          sp.device_ms <= sp.wall_ms * 1.02 && sp.device_ms > 0 &&
                          sp.network_flops.size() >= 3;
      if (!checks) {
        std::cerr << "bench_train_step: " << name << ": the split does not add up (finite " << sp.finite
                  << ", unphased " << sp.stage_ms.count("unphased") << ", device " << sp.device_ms
                  << " ms of " << sp.wall_ms << " ms wall, networks with FLOPs " << sp.network_flops.size()
                  << ")\n";
        ok = false;
      }
    }
    fs::remove_all(dir);
    report.print(std::cout);
    if (!opt.json.empty()) report.write_json(opt.json);
    return ok ? 0 : 1;
  } catch (const std::exception& e) {
    std::cerr << "bench_train_step: " << e.what() << "\n";
    return 1;
  }
}
