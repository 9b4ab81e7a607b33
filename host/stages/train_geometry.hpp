#pragma once
// Everything `ctrlavatar train-geometry DATASET --out AVATAR` does, as a library call: the geometry
// stage of CtrlAvatar (geometry/avatar/: the skinning field, the occupancy field and the IDN,
// trained by Broyden roots through LBS), resumable and NaN-safe, ending with the canonical mesh.
//
// Steps take the training frames in turn (geometry_preset.hpp says which samples each step uses).
// Every `checkpoint_every` steps and at the end the parameters and Adam's state are written to
// checkpoints/step-NNNNNNN.ckpt and avatar.json names it (both written atomically, the checkpoint
// first): a kill at any moment leaves the last good pair. --resume continues from it so that the
// parameters at step S are bit-identical to an uninterrupted run's: nothing a step uses depends on
// the run it happens in (samples from the cache or recomputed identically; the subset of points
// from the seed and the step; Adam's moments and step count from the checkpoint). A loss or a
// gradient that is not finite stops the run, naming the step and the term, and leaves the last
// checkpoint as it was.
//
// At the end: loss.png from loss.jsonl, the canonical mesh (the occupancy field's zero level set
// in canonical space at the preset's resolution, largest component), and the balanced
// inside/outside accuracy on held-out points within 1 cm of the held-out scans.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <ostream>
#include <string>

#include "geometry/avatar/avatar_loss.hpp"
#include "host/ocl/context.hpp"
#include "host/stages/extract.hpp"

namespace ctrlavatar::geometry {

struct TrainGeometryRequest {
  std::filesystem::path dataset, out;
  std::string preset = "cpu";  // a shipped preset, unless `config` names a file
  std::filesystem::path config;
  std::optional<size_t> steps;  // overrides the preset's step count
  bool resume = false;          // continue the avatar in `out` from its last checkpoint
  bool force = false;           // replace an existing avatar in `out`
  std::uint64_t seed = 42;
  bool idn = true;               // false: --no-idn, x_o = x_c
  bool finish = true;            // loss.png, extraction and accuracy once the steps are done
  size_t stop_after = 0;         // stop this run after this many steps, checkpointed (0: run to the end)
  long long inject_nan_at = -1;  // test-only: poison a parameter before this step
  bool terminal = false;         // progress as one updating line (else plain lines)
};

struct TrainGeometryReport {
  size_t steps_done = 0, steps = 0, steps_this_run = 0;
  double seconds = 0, points_per_second = 0;
  LossTerms last;
  bool complete = false;
  std::optional<ExtractReport> extraction;
  std::optional<double> accuracy;  // balanced, on held-out points within 1 cm of the scans
  size_t accuracy_points = 0;
  std::string summary;
};

// Throws LoadError for a bad subject, preset or avatar; NonFiniteLoss (with the step) when the
// loss or a gradient stops being finite; std::runtime_error for an `out` that exists without
// --resume or --force.
TrainGeometryReport train_geometry(ocl::Context& ctx, const TrainGeometryRequest& request,
                                   std::ostream& progress);

}  // namespace ctrlavatar::geometry
