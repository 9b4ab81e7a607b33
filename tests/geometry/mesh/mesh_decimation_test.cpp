// Quadric edge collapse: closed manifolds stay closed with the same genus and close to the shape,
// thin gaps between fingers survive, the link condition is what keeps a thin handle, importance
// moves detail, determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "geometry/mesh/isosurface.hpp"
#include "geometry/mesh/mesh_decimation.hpp"
#include "geometry/mesh/mesh_topology.hpp"
#include "tests/geometry/mesh/mesh_test_shapes.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;
using namespace ctrlavatar::test;

namespace {

IsosurfaceMesh extract(const Sdf& sdf, double half, double cell) {
  IsosurfaceOptions o;
  o.lower = Point::Constant(-half);
  o.upper = Point::Constant(half);
  o.cell_size = cell;
  return extract_isosurface(batched(sdf), o);
}

void expect_closed(const IsosurfaceMesh& mesh, long euler, size_t components) {
  const MeshTopology topology = mesh_topology(mesh.triangles);
  EXPECT_TRUE(topology.closed_manifold());
  EXPECT_EQ(topology.euler_characteristic(), euler);
  EXPECT_EQ(topology.components, components);
  EXPECT_EQ(topology.vertices, static_cast<size_t>(mesh.vertices.rows()));
  EXPECT_EQ(count_self_intersections(mesh.vertices, mesh.triangles), 0u);
}

TEST(Decimation, SphereTenfoldStaysAClosedSphereNearTheSurface) {
  const double R = 0.5;
  const Sdf sdf = sphere_sdf(Point(0.01, 0.02, -0.01), R);
  IsosurfaceMesh mesh = extract(sdf, 0.6, 0.01);
  const size_t input = static_cast<size_t>(mesh.vertices.rows());
  ASSERT_GT(input, 25000u);
  DecimationOptions options;
  options.target_vertices = input / 10;
  const DecimationResult result = decimate(mesh.vertices, mesh.triangles, options);
  EXPECT_TRUE(result.reached_target);
  EXPECT_EQ(static_cast<size_t>(mesh.vertices.rows()), options.target_vertices);
  EXPECT_EQ(result.collapses, input - options.target_vertices);  // each collapse removes one vertex
  expect_closed(mesh, 2, 1);
  // ~3000 vertices on a sphere: edges of ~3.3 cm, whose chords sag 1/8 l^2 / R = 0.3 mm; vertices
  // are placed by the quadrics near the surface: within 0.5 mm (0.1 % of R).
  EXPECT_LT(max_abs_sdf(mesh.vertices, sdf), 5e-4);
  EXPECT_GT(signed_volume(mesh.vertices, mesh.triangles), 0);
}

TEST(Decimation, TorusTenfoldKeepsItsGenus) {
  const Sdf sdf = torus_sdf(0.5, 0.15);
  IsosurfaceMesh mesh = extract(sdf, 0.8, 0.015);
  const size_t input = static_cast<size_t>(mesh.vertices.rows());
  DecimationOptions options;
  options.target_vertices = input / 10;
  EXPECT_TRUE(decimate(mesh.vertices, mesh.triangles, options).reached_target);
  expect_closed(mesh, 0, 1);
  EXPECT_LT(max_abs_sdf(mesh.vertices, sdf), 1e-3);
}

TEST(Decimation, FingersStaySeparateAfterEightfold) {
  IsosurfaceMesh mesh = extract_isosurface(batched(FingerHand::sdf()), FingerHand::options(0.0025));
  DecimationOptions options;
  options.target_vertices = static_cast<size_t>(mesh.vertices.rows()) / 8;
  EXPECT_TRUE(decimate(mesh.vertices, mesh.triangles, options).reached_target);
  expect_closed(mesh, 2, 1);
  int fingers = 0;
  triangle_components(mesh.triangles, above_y(mesh.vertices, mesh.triangles, FingerHand::kPalmTop + 0.01),
                      fingers);
  EXPECT_EQ(fingers, 5);
  EXPECT_LT(max_abs_sdf(mesh.vertices, FingerHand::sdf()), 1e-3);
}

TEST(Decimation, TheLinkConditionIsWhatKeepsAThinHandle) {
  // A thin torus asked down to 4 vertices, the shape guards off: with the link condition it stops
  // at a torus of at least 7 vertices (the fewest a torus can have); without, collapses pinch the
  // tube and the topology breaks.
  const IsosurfaceMesh torus = extract(torus_sdf(0.5, 0.06), 0.7, 0.03);
  ASSERT_EQ(mesh_topology(torus.triangles).euler_characteristic(), 0);
  DecimationOptions options;
  options.target_vertices = 4;
  options.min_triangle_quality = 0;
  options.max_normal_change_degrees = 180;
  IsosurfaceMesh guarded = torus;
  EXPECT_FALSE(decimate(guarded.vertices, guarded.triangles, options).reached_target);
  const MeshTopology kept = mesh_topology(guarded.triangles);
  EXPECT_GE(kept.vertices, 7u);
  EXPECT_TRUE(kept.closed_manifold());
  EXPECT_EQ(kept.euler_characteristic(), 0);

  options.check_link_condition = false;
  IsosurfaceMesh unguarded = torus;
  decimate(unguarded.vertices, unguarded.triangles, options);
  const MeshTopology broken = mesh_topology(unguarded.triangles);
  EXPECT_FALSE(broken.closed_manifold() && broken.euler_characteristic() == 0);
}

TEST(Decimation, ImportanceKeepsMoreVerticesWhereItIsHigh) {
  const Sdf sdf = sphere_sdf(Point::Zero(), 0.5);
  IsosurfaceMesh uniform = extract(sdf, 0.6, 0.02);
  IsosurfaceMesh weighted = uniform;
  DecimationOptions options;
  options.target_vertices = static_cast<size_t>(uniform.vertices.rows()) / 8;
  decimate(uniform.vertices, uniform.triangles, options);
  options.importance = [](const Eigen::Vector3d& p) { return p.x() > 0 ? 100.0 : 1.0; };
  decimate(weighted.vertices, weighted.triangles, options);
  auto positive_x = [](const Vertices& v) {
    return static_cast<double>((v.col(0).array() > 0).count()) / static_cast<double>(v.rows());
  };
  EXPECT_NEAR(positive_x(uniform.vertices), 0.5, 0.05);
  EXPECT_GT(positive_x(weighted.vertices), 0.7);
  EXPECT_TRUE(mesh_topology(weighted.triangles).closed_manifold());
}

TEST(Decimation, IsDeterministic) {
  const Sdf sdf = union_sdf({torus_sdf(0.4, 0.1), sphere_sdf(Point(0.2, 0.1, 0.1), 0.2)});
  IsosurfaceMesh a = extract(sdf, 0.6, 0.015), b = a;
  DecimationOptions options;
  options.target_vertices = 1500;
  decimate(a.vertices, a.triangles, options);
  decimate(b.vertices, b.triangles, options);
  EXPECT_TRUE(a.vertices == b.vertices);
  EXPECT_TRUE(a.triangles == b.triangles);
}

TEST(Decimation, StopsEarlyOnATetrahedronAndRejectsBadInput) {
  Vertices v(4, 3);
  v << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  Triangles t(4, 3);
  t << 0, 2, 1, 0, 1, 3, 1, 2, 3, 0, 3, 2;
  DecimationOptions options;
  options.target_vertices = 4;
  EXPECT_TRUE(decimate(v, t, options).reached_target);
  options.target_vertices = 3;
  EXPECT_THROW(decimate(v, t, options), std::invalid_argument);
  // An octahedron taken to the smallest target stays a closed manifold of at least 4 vertices
  // (the valence guard never flattens a tetrahedron).
  Vertices o(6, 3);
  o << 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1;
  Triangles ot(8, 3);
  ot << 0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5;
  ASSERT_TRUE(mesh_topology(ot).closed_manifold());
  ASSERT_GT(signed_volume(o, ot), 0);
  options.target_vertices = 4;
  options.min_triangle_quality = 0;
  options.max_normal_change_degrees = 180;
  decimate(o, ot, options);
  EXPECT_GE(o.rows(), 4);
  EXPECT_TRUE(mesh_topology(ot).closed_manifold());
  EXPECT_EQ(mesh_topology(ot).euler_characteristic(), 2);
  Triangles bad = t;
  bad(0, 0) = 9;
  options.target_vertices = 4;
  EXPECT_THROW(decimate(v, bad, options), std::invalid_argument);
}

}  // namespace
