#pragma once
// A barycentric lattice of order N on every face of a triangle mesh, for sampling a function of
// the surface (the texture stage's colour field) more finely than the vertices and baking it into
// a texture atlas (host/stages/export.hpp, add_texture_atlas).
//
// Face f with corners (c0, c1, c2) has the nodes (i, j), i, j ≥ 0, i + j ≤ N, at the barycentrics
//   b(i, j) = (1 − (i + j)/N, i/N, j/N)
// ((N+1)(N+2)/2 nodes, numbered row by row: node(i, j) = i(N+1) − i(i−1)/2 + j). Nodes on an edge
// or at a vertex are one point shared by every face that has that edge or vertex, so a function
// sampled on the lattice and interpolated is continuous across the mesh's edges. Points:
//   V + E(N−1) + F(N−1)(N−2)/2   (N = 1: the vertices themselves).
// Inside a face, a value at b is the linear interpolation over the lattice's small triangle that
// holds b: with s = N·(b1, b2), (i, j) = ⌊s⌋ and (u, v) = s − (i, j),
//   u + v ≤ 1: nodes (i, j), (i+1, j), (i, j+1) with weights (1 − u − v, u, v);
//   u + v > 1: nodes (i+1, j), (i, j+1), (i+1, j+1) with weights (1 − v, 1 − u, u + v − 1).
// Order 1 is the plain barycentric blend of the three vertices' values.
#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "geometry/mesh/mesh.hpp"

namespace ctrlavatar::geometry {

struct FaceLattice {
  int order = 1;            // N
  size_t vertex_count = 0;  // points [0, V) are the vertices (a vertex on no face included)
  size_t points = 0;        // distinct lattice points
  size_t per_face = 0;      // (N+1)(N+2)/2
  // F × per_face: the point of face f's node (i, j) at node_point[f·per_face + node(i, j)].
  std::vector<uint32_t> node_point;
  // Per point p ≥ V, at p − V: a face it lies on and its barycentrics there (3 doubles).
  std::vector<uint32_t> point_face;
  std::vector<double> point_barycentric;

  static size_t node(int order, int i, int j) {
    return static_cast<size_t>(i) * static_cast<size_t>(order + 1) -
           static_cast<size_t>(i) * static_cast<size_t>(i - 1) / 2 + static_cast<size_t>(j);
  }
  // The value at barycentrics b (b ≥ 0, Σ b = 1) of face f, interpolated from `values`
  // (points × channels, row-major).
  Eigen::Vector3d interpolate(const std::vector<float>& values, size_t face, const Eigen::Vector3d& b) const;
};

// Throws std::invalid_argument for an order outside [1, 64], a vertex index out of range, or more
// lattice points than 32 bits can number.
FaceLattice face_lattice(const Triangles& triangles, size_t vertex_count, int order);

// Each lattice point's position on the mesh (points × 3): the vertex itself, else Σ_k b_k x[corner k
// of its face]. Throws std::invalid_argument when `vertices` is not the lattice's vertex count.
Vertices lattice_positions(const FaceLattice& lattice, const Vertices& vertices, const Triangles& triangles);

}  // namespace ctrlavatar::geometry
