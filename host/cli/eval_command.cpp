// `ctrlavatar eval AVATAR DATASET [--frames test|train|all] [--baseline AVATAR2] [--out metrics.json]
// [--images DIR | --no-images]`: the posed avatar (and its idn_off, baseline and oracle rows) against
// the subject's scans (host/stages/eval.hpp): a table, metrics.json, a side-by-side PNG per frame.
#include <iostream>

#include "host/cli/commands.hpp"
#include "host/stages/eval.hpp"

namespace ctrlavatar::cli {

Run add_eval(CLI::App& cmd) {
  struct Options {
    EvalRequest request;
    bool no_images = false;
  };
  auto options = std::make_shared<Options>();
  auto& r = options->request;
  cmd.add_option("AVATAR", r.avatar, "the avatar folder (train-geometry's --out, with canonical.ply)")
      ->required();
  cmd.add_option("DATASET", r.dataset, "the subject folder its scans and poses come from")->required();
  cmd.add_option("--frames", r.frames, "which frames: test, train or all (default test)")
      ->check(CLI::IsMember({"test", "train", "all"}));
  cmd.add_option("--baseline", r.baseline,
                 "another avatar to measure beside it (e.g. one trained with --no-idn)");
  cmd.add_option("--out", r.out, "write the metrics as JSON here (docs/formats.md \"Eval metrics\")");
  cmd.add_option("--images", r.images,
                 "folder of the side-by-side PNGs (default: beside --out, METRICS-images/)");
  cmd.add_flag("--no-images", options->no_images, "no PNGs")->excludes("--images");
  cmd.add_option("--samples", r.metrics.samples, "surface samples per mesh (default 10000)")
      ->check(CLI::Range(1, 100000000));
  cmd.add_option("--volume-samples", r.metrics.volume_samples,
                 "grid points for the volume IoU (default 200000; 0: skip)");
  cmd.add_option("--seed", r.metrics.seed, "seed of the surface samples (default 1)");
  add_image_size_option(cmd, "--size", r.image_width, r.image_height,
                        "the PNG's size, all three panels (default 1200x600)");
  return [options](const GlobalOptions& g) {
    auto& req = options->request;
    if (options->no_images)
      req.images.clear();
    else if (req.images.empty() && !req.out.empty())
      req.images = req.out.parent_path() / (req.out.stem().string() + "-images");
    const auto ctx = g.context();
    const auto report = evaluate_avatar(*ctx, req, std::cerr);
    std::cout << report.table;
    if (!req.out.empty()) std::cout << "wrote " << req.out.string() << '\n';
    if (!report.images.empty())
      std::cout << "wrote " << report.images.size() << " images to " << req.images.string() << '\n';
    return 0;
  };
}

}  // namespace ctrlavatar::cli
