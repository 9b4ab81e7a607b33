#pragma once
// Everything `ctrlavatar demo --out DIR` does (the README's first command, through tools/demo.sh):
// the whole pipeline on the built-in subject, every result under one folder that
// `ctrlavatar report` turns into report.md / report.html (docs/formats.md "Demo folders"):
//   subject/        ctrlavatar synth --preset demo --seed 1 (the built-in body, procedural clothes)
//   avatar/         ctrlavatar train-geometry subject --preset cpu (ends with canonical.ply)
//   avatar_no_idn/  the same with --no-idn, when asked for (--baseline: it doubles the training time)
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
  bool force = false;                    // redo every stage
  std::uint64_t seed = 1;                // the subject's seed
  std::string synth_preset = "demo";
  std::string geometry_preset = "cpu";
  std::filesystem::path geometry_config;  // a preset file instead (tests: a tiny one)
  std::optional<size_t> geometry_steps;  // override the preset's steps (quick runs)
  bool baseline = false;                 // also train the --no-idn ablation
  double min_accuracy = 0.85;            // held-out balanced accuracy the avatar must reach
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
