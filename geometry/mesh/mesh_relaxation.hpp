#pragma once
// Better-shaped triangles on a closed mesh without changing its vertex count or topology: edge
// flips where the two triangles are nearly coplanar and the flip raises their worse quality, and
// tangential relaxation (each vertex moved toward its neighbours' centroid within its tangent
// plane, optionally projected back onto a field's zero set). For meshes from extract_isosurface
// and decimate, whose slivers (marching tetrahedra) and long thin triangles (quadric collapse)
// skin and render poorly.
//
// Keeps a closed 2-manifold closed and of the same genus (a flip never creates an edge that
// exists, never leaves a vertex of valence < 3); no move or flip turns a triangle by more than
// max_normal_change_degrees or lowers the worst quality around it. Moves along the surface can
// still bring two parts of a surface closer: check count_self_intersections where gaps are thin.
#include <functional>

#include "geometry/mesh/mesh.hpp"
#include "geometry/mesh/isosurface.hpp"

namespace ctrlavatar::geometry {

struct RelaxationOptions {
  int iterations = 5;
  double step = 0.5;                      // fraction of the way to the neighbours' centroid
  double max_normal_change_degrees = 20;  // per move or flip, for every triangle it changes
  // A flip changes the surface by the tetrahedron of its four vertices: allowed when that
  // tetrahedron's height is at most this fraction of the new edge's length.
  double max_flip_height = 0.02;
  ScalarField field;  // optional: moved vertices are projected back onto its zero set
};

struct RelaxationResult {
  size_t flips = 0;
  size_t moves = 0;
};

// In place; deterministic. Throws std::invalid_argument for an index out of range.
RelaxationResult relax_mesh(Vertices& vertices, Triangles& triangles, const RelaxationOptions& options);

}  // namespace ctrlavatar::geometry
