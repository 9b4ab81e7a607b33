#pragma once
// A warm start for the colour field: before the render loss, fit it straight to per-vertex target
// colours of the canonical mesh (the texture stage takes them from the training scans: each
// vertex's nearest scan vertex in the frame where that scan is closest):
//   L = (1 / 3|B|) Σ_{v∈B} Σ_k (c_k(v) − t_k(v))²,   dL/dc = 2 (c − t) / 3|B|
// over a batch B of vertices drawn at random (with replacement) from those that have a target,
// then Adam. A step costs the field's forward and backward over |B| vertices and no rendering,
// so it is ~V/|B| times cheaper than a render step; the render loss then only has to correct
// what the targets got wrong (occlusion, misalignment, colour between scan vertices).
// This is our addition: the reference starts the colour MLP from its random initialisation.
// The field's points are left at the last batch: set_points (or a TextureStep) before using it.
#include <cstdint>
#include <vector>

#include "host/ocl/context.hpp"
#include "render/color_field.hpp"

namespace ctrlavatar::render {

struct VertexColourFitOptions {
  size_t steps = 200;
  size_t batch = 8192;  // vertices per step
  float lr = 5e-3f;     // Adam (β 0.9, 0.999, ε 1e−8), no clipping
  std::uint64_t seed = 1;
};

struct VertexColourFitReport {
  size_t steps = 0;
  size_t vertices = 0;   // vertices with a target
  double first_mse = 0;  // the batch loss of the first and the last step
  double last_mse = 0;
  double seconds = 0;
};

// positions, normals, targets: V×3 (targets in [0, 1]); has_target: V flags (empty: every vertex).
// Throws std::invalid_argument on mismatched sizes, a target outside [0, 1] or no vertex with a
// target, and std::runtime_error when the loss stops being finite (the parameters then hold the
// last finite step's values only if the caller reloads them: fit before the first checkpoint).
VertexColourFitReport fit_vertex_colours(ocl::Context& ctx, ColourField& field,
                                         const std::vector<float>& positions,
                                         const std::vector<float>& normals, const std::vector<float>& targets,
                                         const std::vector<std::uint8_t>& has_target,
                                         const VertexColourFitOptions& options);

}  // namespace ctrlavatar::render
