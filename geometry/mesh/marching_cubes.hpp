#pragma once
// The mesh of an occupancy grid's zero set (kernels/mesh_marching_cubes.cl: a tetrahedral split
// per cube, see there for why), as an indexed mesh with one vertex per crossed grid edge shared by
// all its triangles.
//
// Order, independent of scheduling: triangles in increasing cell index, within a cell in the fixed
// tetrahedron order; vertices in increasing edge key 8·(lower node) + direction. The per-cell
// counts and triangle keys come from the device in chunks sized by the memory budget (at most
// 32 + 4 + 4 + 4 + 144 bytes a cell: corners, cell, count, first triangle, up to 12 triangles of
// keys); the exclusive scan of the counts, the radix sort of the keys into vertices and the
// largest-component filter (union-find) are on the host.
//
// Normals: n = ∓∇f / |∇f| at the final vertices (− when inside_positive), from the field's
// gradient (a network: its input Jacobian, by the tangent pass); where ∇f is zero or not finite,
// the area-weighted face normal instead (counted in the report).
#include <cstddef>
#include <string>

#include "geometry/mesh/mesh.hpp"
#include "geometry/mesh/occupancy_grid.hpp"

namespace ctrlavatar::geometry {

struct MarchingOptions {
  bool keep_all_components = false;  // false: the component of largest area only
  std::string kernel_options;        // extra build options (tests: -DCTRLAVATAR_MUTATE_WINDING=1)
};

struct MarchedMesh {
  Vertices vertices;
  Triangles triangles;    // counter-clockwise seen from outside
  Vertices normals;       // per vertex, unit; empty when no field was given
  size_t components = 0;  // before the filter
  size_t components_discarded = 0;
  size_t triangles_discarded = 0;
  double area = 0;  // of the kept triangles, box units²
  double area_discarded = 0;
  size_t fallback_normals = 0;  // vertices whose gradient was zero or non-finite
};

// `field` may be null (no normals). Throws std::runtime_error when the grid has no sign-changing
// cell (naming the count of nodes evaluated).
MarchedMesh march_occupancy_grid(ocl::Context& ctx, const OccupancyGrid& grid, GridField* field,
                                 const MarchingOptions& options, const MemoryBudget& budget,
                                 AllocationLog& log);

}  // namespace ctrlavatar::geometry
