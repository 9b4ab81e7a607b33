#pragma once
// Exact distances from points to triangle meshes.
//   closest point of triangle (a, b, c) to p: Ericson, Real-Time Collision Detection 5.1.5 — the
//   Voronoi region of p (a vertex, an edge, or the face) from the signs of
//     d1 = ab·ap, d2 = ac·ap, d3 = ab·bp, d4 = ac·bp, d5 = ab·cp, d6 = ac·cp
//   and the barycentric area terms va = d3 d6 − d5 d4, vb = d5 d2 − d1 d6, vc = d1 d4 − d3 d2.
//   d(p, M) = min over triangles t of |p − closest_t(p)|.
// Two searches: `TriangleTree`, a bounding-volume hierarchy (axis-aligned boxes, median splits of
// the centroids along the longest axis) searched nearest child first, pruning every node whose box
// is no nearer than the best triangle so far (exact, float64, on the host), and `DeviceTriangleTree`,
// the same tree traversed per query in float32 on the device (kernels/mesh_distance.cl), for many
// queries against large meshes. `distance_to_mesh` is the capped uniform-grid search the synthetic
// subjects measure with (host/stages/synth.cpp).
#include <vector>

#include "geometry/mesh/mesh.hpp"
#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"

namespace ctrlavatar::geometry {

// The point of triangle (a, b, c) closest to p.
Eigen::Vector3d closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                          const Eigen::Vector3d& b, const Eigen::Vector3d& c);
// |p − closest_point_on_triangle(p, a, b, c)|.
double point_triangle_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                               const Eigen::Vector3d& c);

// Distance from each point to a triangle mesh, capped at `cap` (exact below it), by a uniform grid
// of cells about a face's size searched in shells outwards.
std::vector<double> distance_to_mesh(const Vertices& points, const Vertices& mesh_vertices,
                                     const Triangles& mesh_triangles, double cap);

// Per query: the distance to the mesh, the closest triangle (an index into the mesh's triangles;
// ties: the first found, deterministic) and the closest point on it.
struct ClosestHits {
  std::vector<double> distance;
  std::vector<int> triangle;
  Vertices point;
};

class TriangleTree {
 public:
  // Copies the mesh. Throws std::invalid_argument for a mesh without triangles or with an index
  // out of range.
  TriangleTree(const Vertices& vertices, const Triangles& triangles, int leaf_size = 4);

  ClosestHits closest(const Vertices& points) const;
  // One query: returns the distance, sets the triangle and the point.
  double closest(const Eigen::Vector3d& p, int& triangle, Eigen::Vector3d& point) const;

  const Vertices& vertices() const { return vertices_; }
  const Triangles& triangles() const { return triangles_; }
  size_t node_count() const { return nodes_.size(); }
  int depth() const { return depth_; }

 private:
  friend class DeviceTriangleTree;
  struct Node {
    Eigen::Vector3d lo, hi;
    int left = -1, right = -1, first = 0, count = 0;  // left < 0: a leaf of order_[first, first + count)
  };
  int build(int first, int count, int depth, const std::vector<Eigen::Vector3d>& centroid);
  Vertices vertices_;
  Triangles triangles_;
  std::vector<int> order_;  // triangle indices in tree order
  std::vector<Node> nodes_;
  int leaf_size_ = 4, depth_ = 0;
};

// The tree on the device: float32 positions and boxes (the boxes of the float positions, so they
// bound what the kernel tests). Queries are processed in chunks sized by the device's memory.
class DeviceTriangleTree {
 public:
  DeviceTriangleTree(ocl::Context& ctx, const TriangleTree& tree);
  // The distances are float32 results widened; the points are the kernel's. `max_chunk` > 0 caps
  // the queries per launch below what the device's memory allows (tests of the chunk tails).
  ClosestHits closest(const Vertices& points, size_t max_chunk = 0);

 private:
  ocl::Context& ctx_;
  const ocl::Program& program_;
  ocl::Buffer<float> vertices_, node_f_;
  ocl::Buffer<std::uint32_t> tri_;
  ocl::Buffer<int> node_i_, order_;
};

}  // namespace ctrlavatar::geometry
