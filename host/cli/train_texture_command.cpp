// `ctrlavatar train-texture DATASET AVATAR [--preset cpu|paper | --config FILE.json] [--resume]
// [--force] [--lbs-only]`: the texture stage (host/stages/train_texture.hpp) on an avatar that
// train-geometry made (with its canonical mesh). `--print-preset NAME` writes a shipped preset's
// JSON to stdout, to copy, edit and pass with --config.
#include <unistd.h>

#include <iostream>

#include "host/base/errors.hpp"
#include "host/cli/commands.hpp"
#include "host/stages/train_texture.hpp"

namespace ctrlavatar::cli {

Run add_train_texture(CLI::App& cmd) {
  struct Options {
    render::TrainTextureRequest request;
    std::string print_preset;
  };
  auto options = std::make_shared<Options>();
  auto& o = *options;
  auto& r = o.request;
  cmd.add_option("DATASET", r.dataset, "the subject folder the avatar was trained from (subject.json)");
  cmd.add_option(
      "AVATAR", r.avatar,
      "the avatar folder (train-geometry's, with canonical.ply); texture/ and canonical_colors.ply go there");
  cmd.add_option("--preset", r.preset, "the shipped settings: cpu|paper (default cpu)")
      ->check(CLI::IsMember(render::texture_preset_names()));
  cmd.add_option("--config", r.config, "a preset file of your own (start from --print-preset)")
      ->check(CLI::ExistingFile)
      ->excludes("--preset");
  cmd.add_flag("--resume", r.resume, "continue the texture run from its last checkpoint (its own preset)");
  cmd.add_flag("--force", r.force, "replace a texture run already in the avatar");
  cmd.add_flag("--lbs-only", r.lbs_only,
               "train posed by LBS only, the reference's way, into texture/lbs-only/ (the comparison)");
  cmd.add_option("--print-preset", o.print_preset, "write a shipped preset's JSON to stdout and stop")
      ->check(CLI::IsMember(render::texture_preset_names()));
  cmd.add_option("--stop-after", r.stop_after,
                 "stop this run after N steps, checkpointed (--resume continues)");
  cmd.add_flag("!--no-finish", r.finish, "stop after the steps: no colours, metrics or renders");
  cmd.add_option("--inject-nan-at", r.inject_nan_at, "")
      ->group("");  // tests: poison a parameter before this step
  return [options](const GlobalOptions& g) {
    auto& opt = *options;
    if (!opt.print_preset.empty()) {
      std::cout << render::texture_preset_text(opt.print_preset);
      return 0;
    }
    if (opt.request.dataset.empty()) throw ArgumentError("train-texture: DATASET is required");
    if (opt.request.avatar.empty()) throw ArgumentError("train-texture: AVATAR is required");
    opt.request.terminal = isatty(STDOUT_FILENO) != 0;
    auto ctx = g.context();
    const auto report = render::train_texture(*ctx, opt.request, std::cout);
    std::cout << std::flush << report.summary << "\nwrote " << report.run_folder.string() << '\n';
    return 0;
  };
}

}  // namespace ctrlavatar::cli
