#pragma once
// Closed surfaces from a signed scalar field on the host: marching tetrahedra over a sparse
// narrow band of a regular grid (cells found coarse-to-fine, so only cells near the surface are
// evaluated). Marching tetrahedra (each cube split into six tetrahedra sharing the main diagonal,
// the same split in every cube) is chosen over the marching-cubes tables because its output is a
// 2-manifold by construction: every tetrahedron face is triangulated the same way from both sides.
// For generated meshes (the built-in body, analytic test shapes). The device extraction of a
// trained occupancy field (ROADMAP: `ctrlavatar extract`) is a separate, kernel-based stage.
#include <Eigen/Core>

#include <functional>

#include "geometry/mesh/mesh.hpp"

namespace ctrlavatar::geometry {

// Evaluates the field at `count` points (xyz interleaved) into `values`: negative inside,
// positive outside, roughly a distance near the surface (so the narrow band can be found).
using ScalarField = std::function<void(const double* xyz, size_t count, double* values)>;

struct IsosurfaceOptions {
  Eigen::Vector3d lower =
      Eigen::Vector3d::Constant(-1.0);  // the field must be positive on the box's boundary
  Eigen::Vector3d upper = Eigen::Vector3d::Constant(1.0);
  double cell_size = 0.01;  // finest cell edge, in the field's units
  int coarse_levels = 3;    // cells are found on grids 2^k coarser first; 0 = evaluate every node (dense)
  // The narrow band assumes the field changes by at most this much per unit of distance (1 for a
  // true distance; a smooth union or a scaled distance can be a little steeper): a coarse cell is
  // refined only when some corner's |value| < lipschitz_bound x its diagonal. Too small a bound
  // can miss thin parts; a larger one costs evaluations, never accuracy.
  double lipschitz_bound = 1.5;
};

struct IsosurfaceMesh {
  Vertices vertices;
  Triangles triangles;  // counter-clockwise seen from outside (the positive side)
};

// Deterministic (same field and options give the same mesh, bit for bit, whatever coarse_levels:
// the band only decides which nodes are evaluated, the triangles come out in cell order). The grid
// has its nodes at lower + i * cell_size and extends past `upper` to a whole number of coarsest
// cells. Values within 1e-6 cell sizes of zero (exact zeros included) are nudged to the positive
// side so that no vertex sits on a node (keeps the output manifold and free of zero-area
// triangles). Throws std::invalid_argument for a non-positive cell size, an empty box, a grid over
// 2^20 nodes a side, a non-finite value, or a field that is not positive on the grid's boundary.
IsosurfaceMesh extract_isosurface(const ScalarField& field, const IsosurfaceOptions& options);

}  // namespace ctrlavatar::geometry
