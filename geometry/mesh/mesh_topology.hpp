#pragma once
// Facts about an indexed triangle mesh that generated meshes are tested against: manifoldness,
// Euler characteristic, connected components, self-intersections.
#include <cstdint>
#include <vector>

#include "geometry/mesh/mesh.hpp"

namespace ctrlavatar::geometry {

struct MeshTopology {
  size_t vertices = 0;  // referenced by at least one triangle
  size_t edges = 0;
  size_t triangles = 0;
  size_t boundary_edges = 0;         // used by one triangle
  size_t non_manifold_edges = 0;     // used by three or more, or twice in the same direction
  size_t non_manifold_vertices = 0;  // the triangles around it do not form one fan
  size_t components = 0;             // connected by shared edges
  long euler_characteristic() const {
    return static_cast<long>(vertices) - static_cast<long>(edges) + static_cast<long>(triangles);
  }
  bool closed_manifold() const {
    return boundary_edges == 0 && non_manifold_edges == 0 && non_manifold_vertices == 0;
  }
};
MeshTopology mesh_topology(const Triangles& triangles);

// Component index per triangle (connected through shared edges), over the triangles with
// keep[t] true (others get -1); `count` receives the number of components.
std::vector<int> triangle_components(const Triangles& triangles, const std::vector<bool>& keep, int& count);

// Pairs of triangles that share no vertex and intersect (exact-enough float64 tests with a uniform
// grid as the broad phase). Stops counting at max_pairs.
size_t count_self_intersections(const Vertices& vertices, const Triangles& triangles,
                                size_t max_pairs = 1000);

}  // namespace ctrlavatar::geometry
