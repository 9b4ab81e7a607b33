#pragma once
// Everything `ctrlavatar extract NETWORK --resolution 256 --out mesh.ply` does, as a library call:
// load an occupancy network, evaluate it hierarchically over its box (geometry/mesh/occupancy_grid),
// march the zero set on the device (geometry/mesh/marching_cubes), keep the largest component, and
// write a binary PLY with the gradient normals (atomically).
//
// NETWORK is an avatar folder (train-geometry's --out: its occupancy field in its box, with its
// preset's margin; the canonical mesh checks of geometry/avatar/canonical_checks.hpp join the
// summary; the avatar's own canonical.ply is not touched unless --out names it), or a lone
// occupancy network described by a small JSON file (paths relative to that file's folder):
//   {"config": "occupancy.json",          nn::MlpConfig JSON (3 inputs, 1 output)
//    "checkpoint": "occupancy.ckpt",      nn/checkpoint.hpp, saved with that config's to_json()
//    "box": [[x0, y0, z0], [x1, y1, z1]], the region to extract, in the network's input units
//    "level": 0,                          optional: the iso-level (default 0)
//    "inside": "positive",                optional: "positive" (logits, default) or "negative" (SDF)
//    "margin": 100}                       optional: the keep rule's Lipschitz margin in logits per
//                                         unit (default 100, measured on a fitted body; 0: sign
//                                         changes only, with the one-cell dilation)
// Unknown keys are errors.
#include <cstddef>
#include <filesystem>
#include <ostream>
#include <string>
#include <vector>

#include "geometry/avatar/avatar_folder.hpp"
#include "geometry/mesh/marching_cubes.hpp"
#include "geometry/mesh/occupancy_grid.hpp"
#include "geometry/mesh/triangle_mesh.hpp"
#include "host/ocl/context.hpp"
#include "nn/mlp.hpp"

namespace ctrlavatar::geometry {

struct ExtractRequest {
  std::filesystem::path network;  // the JSON above
  std::filesystem::path out;      // the .ply to write
  int resolution = 256;           // final cells a side (base · 2^k, ≤ 512)
  int base_resolution = 32;       // first level (= resolution: dense evaluation)
  bool all_components = false;    // keep every component (default: the largest by area)
  size_t decimate_to = 0;         // > 0: quadric-decimate the marched mesh to this many vertices
};

struct ExtractReport {
  std::vector<GridLevelStats> levels;
  size_t points_evaluated = 0, dense_points = 0;
  size_t vertices = 0, triangles = 0;
  size_t marched_vertices = 0;  // before decimation (= vertices without it)
  size_t components = 0, components_discarded = 0;
  double area = 0, area_discarded = 0;
  size_t boundary_inside_nodes = 0;  // > 0: the surface reached the box and was closed there
  size_t fallback_normals = 0;
  MemoryBudget budget;
  AllocationLog allocations;
  bool fused_forward = false;
  double seconds = 0;
  std::vector<std::string> warnings;
  std::string summary;  // one line
};

// Where a network's surface lies: the box to search, the level and which side is inside.
struct FieldSurface {
  GridBox box;
  double level = 0;
  bool inside_positive = true;
  double margin = 100;  // logits per unit (occupancy_grid.hpp)
};

// The same for a network already on the device: request.network is not read. `written`, when
// given, receives the mesh as written to request.out (no read-back).
ExtractReport extract_network_mesh(ocl::Context& ctx, nn::Mlp& mlp, const FieldSurface& surface,
                                   const ExtractRequest& request, std::ostream& progress,
                                   TriangleMesh* written = nullptr);

// The same for any grid field (`fused`: whether its values run nn's fused forward, for the report).
ExtractReport extract_field_mesh(ocl::Context& ctx, GridField& field, bool fused, const FieldSurface& surface,
                                 const ExtractRequest& request, std::ostream& progress,
                                 TriangleMesh* written = nullptr);

// An avatar's canonical mesh: its occupancy field in the manifest's box with its preset's margin,
// and, when the preset's extraction.hands is "body", the body's hands blended in past the wrists
// (geometry/avatar/body_hands.hpp; the summary says so). train-geometry and `extract AVATAR` both
// extract through here.
ExtractReport extract_avatar_mesh(ocl::Context& ctx, nn::Mlp& occupancy, const CanonicalBody& body,
                                  const AvatarManifest& manifest, const ExtractRequest& request,
                                  std::ostream& progress, TriangleMesh* written = nullptr);

// Writes request.out; progress gets one line per level (cells, cells kept, points, time) and one per
// warning. Throws LoadError naming the file and field for a bad NETWORK file, nn::CheckpointError for a
// checkpoint that does not match, std::runtime_error for no surface or non-finite values (with counts).
ExtractReport extract_mesh(ocl::Context& ctx, const ExtractRequest& request, std::ostream& progress);

}  // namespace ctrlavatar::geometry
