#pragma once
// Inside/outside labels against scans that need not be watertight, by generalised winding numbers
// on the device (kernels/mesh_winding_number.cl): ~1 inside, ~0 outside, degrading gracefully across
// holes (a ray-parity test flips the label of whole regions behind one hole). Two evaluators:
// the exact sum over all triangles, and a Barnes-Hut tree (far nodes by a second-order expansion) that is
// O(log F) per query; docs/kernels.md has the math and docs/performance.md the measurements.
#include <cstdint>
#include <vector>

#include "geometry/mesh/triangle_mesh.hpp"
#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"

namespace ctrlavatar::geometry {

class WindingNumbers {
 public:
  // Builds the tree on the host (median splits, leaves of at most `leaf_size` triangles) and
  // uploads the mesh and the tree. Throws for a mesh with structural problems.
  WindingNumbers(ocl::Context& ctx, const TriangleMesh& mesh, size_t leaf_size = 8);

  // Barnes-Hut: a node whose centre is farther than beta x its radius counts as its dipole.
  // beta = 4 keeps values within 0.02 of the exact sum (tests/labels); the error falls as 1/beta^3.
  std::vector<float> evaluate(const std::vector<float>& queries, float beta = 4.0f);
  // The exact sum over every triangle (the reference; O(F) per query).
  std::vector<float> evaluate_exact(const std::vector<float>& queries);

  size_t node_count() const { return node_count_; }

 private:
  ocl::Context& ctx_;
  const ocl::Program& program_;
  size_t triangles_ = 0, node_count_ = 0;
  ocl::Buffer<float> vertices_, node_f_;
  ocl::Buffer<std::uint32_t> tri_;
  ocl::Buffer<int> node_i_;
};

// Labels from winding numbers: 1 where w > threshold.
std::vector<std::uint8_t> inside_labels(const std::vector<float>& winding, float threshold = 0.5f);

}  // namespace ctrlavatar::geometry
