// `ctrlavatar train-geometry DATASET --out AVATAR [--preset cpu|paper | --config FILE.json]
// [--steps N] [--resume] [--force] [--seed N] [--no-idn]`: the geometry stage
// (host/stages/train_geometry.hpp). `--print-preset NAME` writes a shipped preset's JSON to stdout,
// to copy, edit and pass with --config.
#include <unistd.h>

#include <iostream>

#include "geometry/avatar/geometry_preset.hpp"
#include "host/base/errors.hpp"
#include "host/cli/commands.hpp"
#include "host/stages/train_geometry.hpp"

namespace ctrlavatar::cli {

Run add_train_geometry(CLI::App& cmd) {
  struct Options {
    geometry::TrainGeometryRequest request;
    std::string print_preset;
    size_t steps = 0;
    bool no_idn = false;
  };
  auto options = std::make_shared<Options>();
  auto& o = *options;
  auto& r = o.request;
  cmd.add_option("DATASET", r.dataset, "the subject folder (subject.json; `ctrlavatar check` validates it)");
  cmd.add_option(
      "--out", r.out,
      "the avatar folder to write (avatar.json, checkpoints/, loss.jsonl, loss.png, canonical.ply)");
  std::string presets;
  for (const auto& n : geometry::geometry_preset_names()) presets += (presets.empty() ? "" : "|") + n;
  cmd.add_option("--preset", r.preset, "the shipped settings: " + presets + " (default cpu)")
      ->check(CLI::IsMember(geometry::geometry_preset_names()));
  cmd.add_option("--config", r.config, "a preset file of your own (start from --print-preset)")
      ->check(CLI::ExistingFile)
      ->excludes("--preset");
  cmd.add_option("--steps", o.steps, "override the preset's step count");
  cmd.add_flag("--resume", r.resume,
               "continue the avatar in --out from its last checkpoint (its own preset and seed)");
  cmd.add_flag("--force", r.force, "replace an avatar already in --out");
  cmd.add_option("--seed", r.seed, "the seed of the initial parameters and the samples (default 42)");
  cmd.add_flag("--no-idn", o.no_idn, "train without the Invertible Delta Network (x_o = x_c): the ablation");
  cmd.add_option("--print-preset", o.print_preset, "write a shipped preset's JSON to stdout and stop")
      ->check(CLI::IsMember(geometry::geometry_preset_names()));
  cmd.add_option("--stop-after", r.stop_after,
                 "stop this run after N steps, checkpointed (--resume continues)");
  cmd.add_flag("!--no-finish", r.finish, "stop after the steps: no loss plot, extraction or accuracy");
  cmd.add_option("--inject-nan-at", r.inject_nan_at, "")
      ->group("");  // tests: poison a parameter before this step
  return [options](const GlobalOptions& g) {
    auto& opt = *options;
    if (!opt.print_preset.empty()) {
      std::cout << geometry::geometry_preset_text(opt.print_preset);
      return 0;
    }
    if (opt.request.dataset.empty()) throw ArgumentError("train-geometry: DATASET is required");
    if (opt.request.out.empty()) throw ArgumentError("train-geometry: --out is required");
    if (opt.steps > 0) opt.request.steps = opt.steps;
    opt.request.idn = !opt.no_idn;
    opt.request.terminal = isatty(STDOUT_FILENO) != 0;
    auto ctx = g.context();
    const auto report = geometry::train_geometry(*ctx, opt.request, std::cout);
    std::cout << std::flush << report.summary << "\nwrote " << opt.request.out.string() << '\n';
    return 0;
  };
}

}  // namespace ctrlavatar::cli
