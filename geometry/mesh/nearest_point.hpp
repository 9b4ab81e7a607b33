#pragma once
// Nearest point queries on the device (kernels/mesh_nearest.cl): for each query point, the index of
// the closest of a set of points and the squared distance. Deterministic (ties: lowest index).
// Two searches give the same bits: brute force over every point, or through a uniform grid of
// cells built on the host (shells of cells around the query until the unsearched ones are
// provably farther); kAuto takes the grid above 4·10⁷ query × point pairs.
#include <string>
#include <vector>

#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"

namespace ctrlavatar::geometry {

struct NearestResult {
  std::vector<int> index;
  std::vector<float> distance2;
};

enum class NearestSearch { kAuto, kBruteForce, kGrid };

// queries: nq x 3, points: np x 3 (flat floats).
NearestResult nearest_points(ocl::Context& ctx, const std::vector<float>& queries,
                             const std::vector<float>& points, NearestSearch search = NearestSearch::kAuto,
                             const std::string& build_options = {});  // tests: kernel mutations

}  // namespace ctrlavatar::geometry
