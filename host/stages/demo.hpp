#pragma once
// Everything `ctrlavatar demo --out DIR` does (the README's first command, through tools/demo.sh):
// the whole pipeline on the built-in subject, every result under one folder that
// `ctrlavatar report` turns into report.md / report.html (docs/formats.md "Demo folders"):
//   subject/        ctrlavatar synth --preset demo --seed 1 (the built-in body, procedural clothes)
//   avatar/         ctrlavatar train-geometry subject --preset cpu (ends with canonical.ply)
//   avatar_no_idn/  the same with --no-idn, when asked for (--baseline: it doubles the training time)
//   eval/           ctrlavatar eval avatar subject: metrics.json (avatar, idn_off, baseline, oracle), images/
//   avatar/texture/ ctrlavatar train-texture subject avatar --preset cpu (canonical_colors.ply, renders)
//   animation/      ctrlavatar animate avatar --motion <CMU BVH of Debian's assimp-testmodels>, the
//                   first seconds at 30 fps: PLYs, renders, the glb
//   export/avatar.glb  that glb (skeleton, learned weights, colours, the IDN's offsets as morphs)
//   report.md, report.html, timings.json, device.json
// Stages are resumable: a stage whose output is complete is skipped (an interrupted training
// resumes from its checkpoint) unless --force. The stages the pipeline does not have yet are
// named by the report as "not built". The demo fails (non-zero exit) when the avatar misses the
// acceptance thresholds the report checks: an honest failure, not a quiet one.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "host/ocl/context.hpp"

namespace ctrlavatar {

struct DemoRequest {
  std::filesystem::path out = "demo-output";
  bool force = false;      // redo every stage
  std::uint64_t seed = 1;  // the subject's seed
  std::string synth_preset = "demo";
  std::string geometry_preset = "cpu";
  std::filesystem::path geometry_config;  // a preset file instead (tests: a tiny one)
  std::optional<size_t> geometry_steps;   // override the preset's steps (quick runs)
  bool baseline = false;                  // also train the --no-idn ablation
  std::string texture_preset = "cpu";
  std::filesystem::path texture_config;  // a texture preset file instead (tests)
  // A real motion: CMU 01_01 from Debian's assimp-testmodels (installed by tools/install-deps.sh).
  std::filesystem::path motion = "/usr/share/assimp/models/BVH/01_01.bvh";
  size_t motion_frames = 60;  // at 30 fps: two seconds
  // New SMPL-X poses the demo makes itself (synth's built-in sequence with another seed than the
  // subject's: walk, arms, squat), written to animation_smplx/smplx_poses.json and animated; 0: none.
  size_t smplx_frames = 12;
  double min_accuracy = 0.85;  // held-out balanced accuracy the avatar must reach
  bool terminal = false;
};

struct DemoStageTime {
  std::string stage;
  double seconds = 0;
  bool skipped = false;  // done by an earlier run
};

struct DemoReport {
  std::vector<DemoStageTime> stages;
  std::vector<std::string> failures;  // missed thresholds, named with their values
  std::string summary;
  bool ok() const { return failures.empty(); }
};

DemoReport run_demo(ocl::Context& ctx, const DemoRequest& request, std::ostream& progress);

}  // namespace ctrlavatar
