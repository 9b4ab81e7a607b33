// `ctrlavatar synth [--preset tiny|demo] [--body BODY] [--motion FILE] [--seed N] --out DIR`: a
// clothed, textured synthetic subject with its ground truth (host/stages/synth.hpp, docs/formats.md).
#include <iostream>
#include <memory>

#include "host/cli/commands.hpp"
#include "host/ocl/context.hpp"
#include "host/stages/synth.hpp"

namespace ctrlavatar::cli {

void add_synth_command(CLI::App& app, const GlobalOptions& g, Action& action) {
  auto* cmd = app.add_subcommand("synth", "write a synthetic clothed, textured subject (scans, poses, ground truth, contact sheet)");
  static SynthRequest request;
  static std::string up;
  static bool no_measure = false;
  cmd->add_option("--preset", request.preset, "tiny (a few frames, seconds; for tests) or demo (default tiny)")
      ->check(CLI::IsMember({"tiny", "demo"}));
  cmd->add_option("--body", request.body,
                  "body model: a SMPL-X .npz or a skinned .glb/.gltf (with --map, or BODY.joints.json beside it); "
                  "default: the built-in body");
  cmd->add_option("--map", request.joint_map, "glTF body: the SMPL-X to rig joint map (as makehuman-cc0.joints.json)");
  cmd->add_option("--motion", request.motion, "motion: .bvh, or SMPL-X poses (.npy/.npz/.json); default: the built-in sequence");
  cmd->add_option("--motion-up", up, "the capture frame of a motion file that does not say (.npy): Y or Z")
      ->check(CLI::IsMember({"Y", "Z", "y", "z"}));
  cmd->add_option("--garment", request.garments,
                  "garment binding file(s) (<name>.binding.json + <name>.obj, docs/formats.md) instead of the procedural top and trousers");
  cmd->add_option("--frames", request.frames, "number of frames (default: the preset's)");
  cmd->add_option("--seed", request.seed, "seed of the texture, fold phases and motion jitter (default 1)");
  cmd->add_option("--out", request.out, "the subject folder to write")->required();
  cmd->add_flag("--overwrite", request.overwrite, "replace the output folder if it exists");
  cmd->add_flag("--no-measure", no_measure, "skip the garment-inside measurement (needs no OpenCL device)");
  cmd->callback([&action, &g] {
    action = [&g] {
      if (!up.empty()) request.motion_up = (up == "Z" || up == "z") ? geometry::UpAxis::Z : geometry::UpAxis::Y;
      std::unique_ptr<ocl::Context> ctx;
      if (!no_measure) ctx = ocl::Context::create(g.device);
      synthesize(request, ctx.get(), std::cout);
      return 0;
    };
  });
}

}  // namespace ctrlavatar::cli
