#pragma once
// Nearest point queries on the device (kernels/mesh_nearest.cl): for each query point, the index of
// the closest of a set of points and the squared distance. Deterministic (ties: lowest index).
#include <vector>

#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"

namespace ctrlavatar::geometry {

struct NearestResult {
  std::vector<int> index;
  std::vector<float> distance2;
};

// queries: nq x 3, points: np x 3 (flat floats).
NearestResult nearest_points(ocl::Context& ctx, const std::vector<float>& queries,
                             const std::vector<float>& points);

}  // namespace ctrlavatar::geometry
