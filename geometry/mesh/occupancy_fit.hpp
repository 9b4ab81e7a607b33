#pragma once
// Fitting an occupancy network (nn::Mlp, one logit, positive inside) to a closed mesh, for tests and
// benchmarks that need a network which really represents a shape (extraction measured on fitted
// networks, not on set weights).
//
// Data: a pool of `pool_points` points drawn once from a fixed seed —
//   near   near_fraction of them: area-weighted surface samples (geometry/mesh/metrics.hpp
//          sample_surface) moved by an isotropic N(0, σ²) offset, σ cycling through `sigmas`
//   box    the rest uniform in `box`
// labelled once by generalised winding numbers (geometry/mesh/winding_number.hpp, w > ½ inside).
// Training: `steps` Adam steps (nn/optimizer.hpp) of the mean BCE with logits (nn/loss.hpp) on
// batches of `batch` points taken in order from the pool, reshuffled (seeded) every epoch; the
// learning rate steps down ×0.3 at 60 % and 85 % of the steps. Fixed seeds and a fixed step count:
// the same bits every run (never a wall-clock budget).
#include <cstdint>
#include <vector>

#include "geometry/mesh/occupancy_grid.hpp"
#include "geometry/mesh/triangle_mesh.hpp"
#include "host/ocl/context.hpp"
#include "nn/mlp.hpp"
#include "nn/parameters.hpp"

namespace ctrlavatar::geometry {

struct OccupancyFitOptions {
  GridBox box;  // uniform samples (and the extraction box)
  size_t pool_points = size_t{1} << 18;
  double near_fraction = 0.75;
  std::vector<double> sigmas = {0.005, 0.02, 0.08};  // box units (metres for a body)
  size_t batch = 4096;
  size_t steps = 1000;
  float lr = 1e-3f;
  std::uint64_t seed = 1;
  size_t accuracy_points = 16384;  // of the pool (shuffled), classified after training
};

struct OccupancyFitReport {
  size_t steps = 0;
  double first_loss = 0;       // BCE of the first batch
  double final_loss = 0;       // mean BCE of the last min(20, steps) batches
  double inside_fraction = 0;  // of the pool's labels
  double pool_accuracy = 0;    // sign of the logit against the label on the first accuracy_points of the pool
  double seconds = 0;          // wall time of the training loop (reported, never used to stop)
};

// Trains `mlp` (declared in `store`, allocated and initialised by the caller) on `mesh`, which must be
// closed for the labels to mean inside. Throws std::invalid_argument for a mesh with structural problems
// or no area, or options that cannot train (no steps, an empty batch, a pool smaller than a batch).
OccupancyFitReport fit_occupancy(ocl::Context& ctx, nn::Mlp& mlp, nn::ParameterStore& store,
                                 const TriangleMesh& mesh, const OccupancyFitOptions& options);

}  // namespace ctrlavatar::geometry
