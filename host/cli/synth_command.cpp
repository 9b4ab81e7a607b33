// `ctrlavatar synth [--preset tiny|demo] [--body BODY] [--motion FILE] [--seed N] --out DIR`: a
// clothed, textured synthetic subject with its ground truth (host/stages/synth.hpp, docs/formats.md).
#include <iostream>
#include <memory>

#include "host/cli/commands.hpp"
#include "host/ocl/context.hpp"
#include "host/stages/synth.hpp"

namespace ctrlavatar::cli {

Run add_synth(CLI::App& cmd) {
  auto request = std::make_shared<SynthRequest>();
  auto no_measure = std::make_shared<bool>(false);
  auto& r = *request;
  cmd.add_option("--preset", r.preset, "tiny (a few frames, seconds; for tests) or demo (default tiny)")
      ->check(CLI::IsMember({"tiny", "demo"}));
  cmd.add_option(
      "--body", r.body,
      "body model: a SMPL-X .npz or a skinned .glb/.gltf (with --map, or BODY.joints.json beside it); "
      "default: the built-in body");
  cmd.add_option("--map", r.joint_map,
                 "glTF body: the SMPL-X to rig joint map (as makehuman-cc0.joints.json)");
  cmd.add_option("--motion", r.motion,
                 "motion: .bvh, or SMPL-X poses (.npy/.npz/.json); default: the built-in sequence");
  add_up_axis_option(cmd, "--motion-up", r.motion_up,
                     "the capture frame of a motion file that does not say (.npy): Y or Z");
  cmd.add_option("--garment", r.garments,
                 "garment binding file(s) (<name>.binding.json + <name>.obj, docs/formats.md) instead of the "
                 "procedural top and trousers");
  cmd.add_option("--frames", r.frames, "number of frames (default: the preset's)");
  cmd.add_option("--seed", r.seed, "seed of the texture, fold phases and motion jitter (default 1)");
  cmd.add_option("--out", r.out, "the subject folder to write")->required();
  cmd.add_flag("--overwrite", r.overwrite, "replace the output folder if it exists");
  cmd.add_flag("--no-measure", *no_measure, "skip the garment-inside measurement (needs no OpenCL device)");
  return [request, no_measure](const GlobalOptions& g) {
    std::unique_ptr<ocl::Context> ctx;
    if (!*no_measure) ctx = g.context();
    synthesize(*request, ctx.get(), std::cout);
    return 0;
  };
}

}  // namespace ctrlavatar::cli
