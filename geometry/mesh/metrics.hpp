#pragma once
// Geometry metrics between a mesh A (e.g. a reconstruction) and a mesh B (e.g. the ground truth),
// with the reference's definitions (../shared/spec/REFERENCE.md, "Metrics"):
//   samples     S_A, S_B: N points per mesh, area-weighted (a triangle with probability area/total,
//               then uniform in it: p = (1 − √r1) a + √r1 (1 − r2) b + √r1 r2 c), fixed seed
//   distances   d(s, M) exact point-to-triangle (geometry/mesh/mesh_distance.hpp), never
//               sample-to-sample (which adds the sample spacing to every distance)
//   CD          = ½ (mean_{s∈S_A} d(s, B) + mean_{s∈S_B} d(s, A))            in mm
//   CD-MAX      = ½ (max_{s∈S_A} d(s, B) + max_{s∈S_B} d(s, A))              in mm
//   NC          = ½ (mean_{S_A} |n_s · n'_s| + mean_{S_B} |n_s · n'_s|), n_s the normal of the
//               sample's triangle, n'_s that of the closest triangle of the other mesh
//   bbox IoU    = vol(box_A ∩ box_B) / vol(box_A ∪ box_B) (what the reference calls IoU)
//   volume IoU  = |{q : w_A(q) > ½ and w_B(q) > ½}| / |{q : w_A(q) > ½ or w_B(q) > ½}| over one
//               jittered grid of points q (one per cell, a fixed seed) in the union of the two
//               boxes, w the generalised winding number (works on open scans)
// Regions (all, hands, face): a sample takes the label of the nearest vertex of its triangle (largest
// barycentric weight); on a mesh without labels, that of the nearest vertex of its closest triangle
// on the other mesh. Labels are the body parts of geometry/body/body_model.hpp (0 body, 1 face,
// 2 left hand, 3 right hand). A region's CD uses its samples on both meshes against the whole
// other mesh, so a region's boundary adds no false distance.
#include <cstdint>
#include <string>
#include <vector>

#include "geometry/mesh/mesh.hpp"
#include "geometry/mesh/triangle_mesh.hpp"
#include "host/ocl/context.hpp"

namespace ctrlavatar::geometry {

struct SurfaceSamples {
  Vertices points;
  std::vector<int> triangle;        // the triangle each sample lies in
  std::vector<int> nearest_corner;  // 0, 1, 2: the triangle's vertex with the largest barycentric weight
};

// n area-weighted samples (deterministic from the seed). Throws std::invalid_argument for a mesh
// with no area.
SurfaceSamples sample_surface(const Vertices& vertices, const Triangles& triangles, size_t n, uint64_t seed);

enum class DistanceBackend { Automatic, Host, Device };

struct MetricsOptions {
  size_t samples = 10000;  // per mesh
  uint64_t seed = 1;
  size_t volume_samples =
      200000;  // grid cells in the box of the union (those outside both boxes are dropped)
  // Automatic: the device when a context is given and the work is large (≥ 100k samples or a mesh
  // of ≥ 200k triangles), else the host's float64 tree (docs/performance.md has both timed).
  DistanceBackend distances = DistanceBackend::Automatic;
};

struct RegionMetrics {
  std::string region;  // "all", "hands", "face"
  size_t samples_a = 0, samples_b = 0;
  double mean_a_to_b_mm = 0, mean_b_to_a_mm = 0, max_a_to_b_mm = 0, max_b_to_a_mm = 0;
  double cd_mm = 0, cd_max_mm = 0, nc = 0;
};

struct MeshMetrics {
  std::vector<RegionMetrics> regions;  // "all" first; hands/face when labels are given and sampled
  double bbox_iou = 0;
  double volume_iou = -1;    // -1: not measured (no device); NaN when neither mesh encloses a point
  size_t volume_points = 0;  // grid points inside the union of the boxes
  bool distances_on_device = false;
};

// Positions in metres. `labels_a` / `labels_b`: empty, or one per vertex. `ctx`: the device for the
// winding numbers (volume IoU) and large distance queries; nullptr measures everything else on
// the host. Throws std::invalid_argument for meshes without area or labels of the wrong length.
MeshMetrics compare_meshes(const TriangleMesh& a, const TriangleMesh& b, const MetricsOptions& options,
                           ocl::Context* ctx, const std::vector<std::uint8_t>& labels_a = {},
                           const std::vector<std::uint8_t>& labels_b = {});

// The flat arrays of a TriangleMesh as the Eigen types of mesh.hpp.
Vertices mesh_vertices(const TriangleMesh& mesh);
Triangles mesh_triangles(const TriangleMesh& mesh);

}  // namespace ctrlavatar::geometry
