#pragma once
// Everything `ctrlavatar compare A B [--samples N] [--out m.json]` does, as a library call: read two
// meshes (PLY or OBJ, metres), measure CD / CD-MAX / NC / bounding-box and volume IoU
// (geometry/mesh/metrics.hpp, the reference's definitions), and optionally write the numbers as
// JSON (docs/formats.md, "Geometry metrics") through a temporary name.
#include <filesystem>
#include <string>

#include "geometry/mesh/metrics.hpp"
#include "host/ocl/context.hpp"

namespace ctrlavatar {

struct CompareRequest {
  std::filesystem::path a, b;        // .ply or .obj
  geometry::MetricsOptions options;  // samples, seed, volume samples, distance backend
  std::filesystem::path out;         // empty: no JSON
  // Optional per-vertex body-part labels (.npy, one integer per vertex: 0 body, 1 face, 2 left hand,
  // 3 right hand, as geometry/body/body_model.hpp), for the hands and face rows; either one suffices
  // (the other mesh's samples take the label of their closest triangle).
  std::filesystem::path labels_a, labels_b;
};

struct CompareReport {
  geometry::MeshMetrics metrics;
  size_t vertices_a = 0, triangles_a = 0, vertices_b = 0, triangles_b = 0;
  double seconds = 0;
  std::string json;   // what was (or would be) written to `out`
  std::string table;  // a few lines for a terminal
};

// Throws geometry::LoadError naming the file for unreadable meshes, meshes with bad indices or
// coordinates, without triangles or without area, and label files of the wrong length or values;
// std::runtime_error naming `out` when it cannot be written. `ctx` nullptr: no volume IoU, distances on the
// host.
CompareReport compare_mesh_files(const CompareRequest& request, ocl::Context* ctx);

}  // namespace ctrlavatar
