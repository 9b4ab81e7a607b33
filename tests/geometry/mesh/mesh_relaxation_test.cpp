// Edge flips and tangential relaxation: better triangles, same topology, same shape.
#include <gtest/gtest.h>

#include <algorithm>
#include <stdexcept>

#include "geometry/mesh/isosurface.hpp"
#include "geometry/mesh/mesh_decimation.hpp"
#include "geometry/mesh/mesh_relaxation.hpp"
#include "geometry/mesh/mesh_topology.hpp"
#include "tests/geometry/mesh/mesh_test_shapes.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;
using namespace ctrlavatar::test;

namespace {

std::vector<double> qualities(const Vertices& v, const Triangles& t) {
  std::vector<double> q;
  for (Eigen::Index f = 0; f < t.rows(); ++f) {
    const Point a = v.row(t(f, 0)), b = v.row(t(f, 1)), c = v.row(t(f, 2));
    q.push_back(2 * std::sqrt(3.0) * (b - a).cross(c - a).norm() /
                ((b - a).squaredNorm() + (c - b).squaredNorm() + (a - c).squaredNorm()));
  }
  std::sort(q.begin(), q.end());
  return q;
}

double fraction_below(const std::vector<double>& sorted, double q) {
  return static_cast<double>(std::lower_bound(sorted.begin(), sorted.end(), q) - sorted.begin()) /
         static_cast<double>(sorted.size());
}

TEST(Relaxation, DecimatedFingersGetBetterTrianglesAndKeepTheirShape) {
  const Sdf sdf = FingerHand::sdf();
  IsosurfaceMesh mesh = extract_isosurface(batched(sdf), FingerHand::options(0.0025));
  DecimationOptions decimation;
  decimation.target_vertices = static_cast<size_t>(mesh.vertices.rows()) / 8;
  decimate(mesh.vertices, mesh.triangles, decimation);
  const std::vector<double> before = qualities(mesh.vertices, mesh.triangles);
  const double error_before = max_abs_sdf(mesh.vertices, sdf);
  const Eigen::Index vertex_count = mesh.vertices.rows();

  RelaxationOptions options;
  options.field = batched(sdf);
  const RelaxationResult result = relax_mesh(mesh.vertices, mesh.triangles, options);
  EXPECT_GT(result.flips, 0u);
  EXPECT_GT(result.moves, 0u);
  const std::vector<double> after = qualities(mesh.vertices, mesh.triangles);
  EXPECT_EQ(mesh.vertices.rows(), vertex_count);
  EXPECT_GE(after.front(), before.front());                                  // the worst triangle is no worse
  EXPECT_LT(fraction_below(after, 0.3), 0.5 * fraction_below(before, 0.3));  // far fewer thin ones
  EXPECT_GT(after[after.size() / 2], before[before.size() / 2]);             // a better median

  const MeshTopology topology = mesh_topology(mesh.triangles);
  EXPECT_TRUE(topology.closed_manifold());
  EXPECT_EQ(topology.euler_characteristic(), 2);
  EXPECT_EQ(count_self_intersections(mesh.vertices, mesh.triangles), 0u);
  int fingers = 0;
  triangle_components(mesh.triangles, above_y(mesh.vertices, mesh.triangles, FingerHand::kPalmTop + 0.01),
                      fingers);
  EXPECT_EQ(fingers, 5);
  // Projected back onto the field: vertices no further from the surface than before (+5 %).
  EXPECT_LE(max_abs_sdf(mesh.vertices, sdf), 1.05 * error_before);
}

// A torus (R 0.5, r 0.15) extracted at 2 cm: the mesh both torus tests relax.
IsosurfaceMesh torus_mesh() {
  IsosurfaceOptions o;
  o.lower = Point::Constant(-0.8);
  o.upper = Point::Constant(0.8);
  o.cell_size = 0.02;
  return extract_isosurface(batched(torus_sdf(0.5, 0.15)), o);
}

TEST(Relaxation, WithoutAFieldATorusKeepsItsGenusAndVolume) {
  IsosurfaceMesh mesh = torus_mesh();
  const double volume = signed_volume(mesh.vertices, mesh.triangles);
  const double worst = qualities(mesh.vertices, mesh.triangles).front();
  IsosurfaceMesh again = mesh;
  const RelaxationOptions options;
  relax_mesh(mesh.vertices, mesh.triangles, options);
  const MeshTopology topology = mesh_topology(mesh.triangles);
  EXPECT_TRUE(topology.closed_manifold());
  EXPECT_EQ(topology.euler_characteristic(), 0);
  EXPECT_EQ(count_self_intersections(mesh.vertices, mesh.triangles), 0u);
  // Tangential moves keep the volume (plain Laplacian smoothing would shrink it by ~0.4 % here).
  EXPECT_NEAR(signed_volume(mesh.vertices, mesh.triangles) / volume, 1.0, 1e-3);
  EXPECT_GE(qualities(mesh.vertices, mesh.triangles).front(), worst);

  relax_mesh(again.vertices, again.triangles, options);  // deterministic
  EXPECT_TRUE(again.vertices == mesh.vertices);
  EXPECT_TRUE(again.triangles == mesh.triangles);
}

TEST(Relaxation, TheGuardsHoldAgainstAnOvershootingStep) {
  // Moving 1.8 times the way to the centroid would fold triangles (over a thousand intersecting
  // pairs here without the guards); the guards refuse those moves.
  IsosurfaceMesh mesh = torus_mesh();
  const double worst = qualities(mesh.vertices, mesh.triangles).front();
  RelaxationOptions options;
  options.step = 1.8;
  EXPECT_GT(relax_mesh(mesh.vertices, mesh.triangles, options).moves, 0u);
  EXPECT_TRUE(mesh_topology(mesh.triangles).closed_manifold());
  EXPECT_EQ(count_self_intersections(mesh.vertices, mesh.triangles), 0u);
  EXPECT_GE(qualities(mesh.vertices, mesh.triangles).front(), worst);
}

TEST(Relaxation, RejectsAnIndexOutOfRange) {
  Vertices v = Vertices::Zero(3, 3);
  Triangles t(1, 3);
  t << 0, 1, 3;
  EXPECT_THROW(relax_mesh(v, t, RelaxationOptions()), std::invalid_argument);
}

}  // namespace
