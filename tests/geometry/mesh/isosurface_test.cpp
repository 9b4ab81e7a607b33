// Marching tetrahedra over a narrow band: topology, accuracy, orientation, separation of close
// parts, zeros on nodes, sparse == dense, determinism.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <stdexcept>

#include "geometry/mesh/isosurface.hpp"
#include "geometry/mesh/mesh_topology.hpp"
#include "tests/geometry/mesh/mesh_test_shapes.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;
using namespace ctrlavatar::test;

namespace {

const double kPi = 3.14159265358979323846;

IsosurfaceOptions box_options(double half, double cell, int levels = 3) {
  IsosurfaceOptions o;
  o.lower = Point::Constant(-half);
  o.upper = Point::Constant(half);
  o.cell_size = cell;
  o.coarse_levels = levels;
  return o;
}

TEST(Isosurface, SphereIsAClosedOutwardSphereWithinTheInterpolationBound) {
  const double R = 0.4, h = 0.01;  // R / h = 40
  const Sdf sdf = sphere_sdf(Point(0.013, -0.007, 0.002), R);
  const IsosurfaceMesh mesh = extract_isosurface(batched(sdf), box_options(0.5, h));
  const MeshTopology topology = mesh_topology(mesh.triangles);
  EXPECT_TRUE(topology.closed_manifold());
  EXPECT_EQ(topology.euler_characteristic(), 2);
  EXPECT_EQ(topology.components, 1u);
  EXPECT_EQ(topology.vertices, static_cast<size_t>(mesh.vertices.rows()));  // no unused vertex

  // A vertex is the root of the linear interpolant along a grid edge of length l <= sqrt(3) h.
  // Along a line the sphere's distance is convex with second derivative <= 1 / (distance to the
  // centre), so the chord lies above it and the vertex is inside, by at most l^2 / (8 (R - l)).
  const double l = std::sqrt(3.0) * h;
  const double bound = l * l / (8 * (R - l));
  ASSERT_LT(bound, 0.01 * h);
  double deepest = 0, outermost = -1;
  for (Eigen::Index i = 0; i < mesh.vertices.rows(); ++i) {
    const double d = sdf(mesh.vertices.row(i).transpose());
    deepest = std::min(deepest, d);
    outermost = std::max(outermost, d);
  }
  EXPECT_GE(deepest, -bound);
  EXPECT_LE(outermost, 1e-12);
  // And the bound is not loose by orders of magnitude: some vertex comes within 10x of it.
  EXPECT_LT(deepest, -0.1 * bound);

  // Triangles with vertices inside the ball lie inside it, so the volume is below the ball's; the
  // faces sag inside by at most the vertex error plus e^2 / (8 R) for edges e <= l.
  const double volume = signed_volume(mesh.vertices, mesh.triangles);
  const double ball = 4.0 / 3.0 * kPi * R * R * R;
  EXPECT_GT(volume, 0);  // outward orientation
  EXPECT_LT(volume, ball);
  EXPECT_GT(volume, 4.0 / 3.0 * kPi * std::pow(R - bound - l * l / (8 * R), 3));
  // The area of a piecewise-linear surface converges more slowly (facet normals err by O(h / R)
  // in angle, so area by O((h/R)^2) but with a larger constant): 0.5 % at R / h = 40.
  EXPECT_NEAR(surface_area(mesh.vertices, mesh.triangles) / (4 * kPi * R * R), 1.0, 0.005);

  // Every facet faces away from the centre.
  size_t inward = 0;
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    const Point a = mesh.vertices.row(mesh.triangles(f, 0)), b = mesh.vertices.row(mesh.triangles(f, 1)),
                c = mesh.vertices.row(mesh.triangles(f, 2));
    inward += (b - a).cross(c - a).dot((a + b + c) / 3 - Point(0.013, -0.007, 0.002)) <= 0;
  }
  EXPECT_EQ(inward, 0u);
}

TEST(Isosurface, TorusHasEulerCharacteristicZero) {
  const IsosurfaceMesh mesh = extract_isosurface(batched(torus_sdf(0.5, 0.15)), box_options(0.8, 0.02));
  const MeshTopology topology = mesh_topology(mesh.triangles);
  EXPECT_TRUE(topology.closed_manifold());
  EXPECT_EQ(topology.euler_characteristic(), 0);
  EXPECT_EQ(topology.components, 1u);
  EXPECT_GT(signed_volume(mesh.vertices, mesh.triangles), 0);
  EXPECT_NEAR(signed_volume(mesh.vertices, mesh.triangles) / (2 * kPi * kPi * 0.5 * 0.15 * 0.15), 1.0, 0.01);
}

TEST(Isosurface, TwoSpheresAFewCellsApartStayTwoComponents) {
  const double h = 0.01, gap = 2.5 * h;  // the coarsest cells (8 h) span the gap
  const Sdf sdf = union_sdf(
      {sphere_sdf(Point(-0.2 - gap / 2, 0, 0), 0.2), sphere_sdf(Point(0.2 + gap / 2, 0.003, 0), 0.2)});
  const IsosurfaceMesh mesh = extract_isosurface(batched(sdf), box_options(0.6, h));
  const MeshTopology topology = mesh_topology(mesh.triangles);
  EXPECT_TRUE(topology.closed_manifold());
  EXPECT_EQ(topology.components, 2u);
  EXPECT_EQ(topology.euler_characteristic(), 4);
  EXPECT_EQ(count_self_intersections(mesh.vertices, mesh.triangles), 0u);
}

TEST(Isosurface, FingersSixMillimetresApartStaySeparate) {
  const IsosurfaceMesh mesh = extract_isosurface(batched(FingerHand::sdf()), FingerHand::options(0.0025));
  const MeshTopology topology = mesh_topology(mesh.triangles);
  EXPECT_TRUE(topology.closed_manifold());
  EXPECT_EQ(topology.euler_characteristic(), 2);
  EXPECT_EQ(topology.components, 1u);
  EXPECT_EQ(count_self_intersections(mesh.vertices, mesh.triangles), 0u);
  int fingers = 0;
  triangle_components(mesh.triangles, above_y(mesh.vertices, mesh.triangles, FingerHand::kPalmTop + 0.01),
                      fingers);
  EXPECT_EQ(fingers, 5);
}

TEST(Isosurface, ZerosOnGridNodesAreNudgedToAClosedManifold) {
  // A cube whose faces lie on grid nodes (binary-exact coordinates): its distance is exactly zero
  // on every face node.
  const Sdf cube = box_sdf(Point::Zero(), Point::Constant(0.5));
  std::atomic<size_t> zeros{0};
  const ScalarField field = [&](const double* xyz, size_t count, double* values) {
    batched(cube)(xyz, count, values);
    for (size_t i = 0; i < count; ++i) zeros += values[i] == 0.0;
  };
  const IsosurfaceMesh mesh = extract_isosurface(field, box_options(1.0, 0.125, 2));
  ASSERT_GT(zeros.load(), 50u);
  const MeshTopology topology = mesh_topology(mesh.triangles);
  EXPECT_TRUE(topology.closed_manifold());
  EXPECT_EQ(topology.euler_characteristic(), 2);
  EXPECT_EQ(topology.components, 1u);
  // Inside the cube (the face nodes count as outside), less at most the 12 edges chamfered by one
  // cell (h^2 / 2 each per unit length).
  const double volume = signed_volume(mesh.vertices, mesh.triangles);
  EXPECT_LE(volume, 1.0);
  EXPECT_GT(volume, 1.0 - 12 * 0.125 * 0.125 / 2);
  // No triangle collapses to zero area (no two vertices on one node).
  double smallest = 1;
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    const Point a = mesh.vertices.row(mesh.triangles(f, 0)), b = mesh.vertices.row(mesh.triangles(f, 1)),
                c = mesh.vertices.row(mesh.triangles(f, 2));
    smallest = std::min(smallest, (b - a).cross(c - a).norm());
  }
  EXPECT_GT(smallest, 0.0);
}

TEST(Isosurface, NarrowBandEqualsDenseBitForBitAndIsDeterministic) {
  const Sdf sdf = union_sdf({torus_sdf(0.45, 0.12), sphere_sdf(Point(0.1, 0.2, 0.3), 0.25),
                             capsule_sdf(Point(-0.5, -0.5, -0.4), Point(0.3, -0.4, 0.5), 0.07)});
  std::atomic<size_t> evaluations{0};
  const ScalarField field = [&](const double* xyz, size_t count, double* values) {
    evaluations += count;
    batched(sdf)(xyz, count, values);
  };
  const IsosurfaceMesh dense = extract_isosurface(field, box_options(0.8, 0.02, 0));
  const size_t dense_evaluations = evaluations.exchange(0);
  const IsosurfaceMesh sparse = extract_isosurface(field, box_options(0.8, 0.02, 3));
  const size_t sparse_evaluations = evaluations.exchange(0);
  const IsosurfaceMesh again = extract_isosurface(field, box_options(0.8, 0.02, 3));
  const IsosurfaceMesh two_levels = extract_isosurface(field, box_options(0.8, 0.02, 2));

  EXPECT_EQ(dense_evaluations, 81u * 81 * 81);
  EXPECT_LT(sparse_evaluations, dense_evaluations / 3);  // the band is what is evaluated
  ASSERT_GT(dense.triangles.rows(), 1000);
  EXPECT_TRUE(mesh_topology(dense.triangles).closed_manifold());
  for (const IsosurfaceMesh* other : {&sparse, &again, &two_levels}) {
    ASSERT_EQ(other->vertices.rows(), dense.vertices.rows());
    ASSERT_EQ(other->triangles.rows(), dense.triangles.rows());
    EXPECT_TRUE(other->vertices == dense.vertices);
    EXPECT_TRUE(other->triangles == dense.triangles);
  }
}

TEST(Isosurface, RejectsBadOptionsAndFieldsNegativeOnTheBoundary) {
  const ScalarField sphere = batched(sphere_sdf(Point::Zero(), 0.5));
  EXPECT_THROW(extract_isosurface(sphere, box_options(1.0, 0.0)), std::invalid_argument);
  IsosurfaceOptions empty = box_options(1.0, 0.1);
  empty.upper.x() = empty.lower.x();
  EXPECT_THROW(extract_isosurface(sphere, empty), std::invalid_argument);
  EXPECT_THROW(extract_isosurface(batched(sphere_sdf(Point::Zero(), 1.5)), box_options(1.0, 0.1)),
               std::invalid_argument);
  const ScalarField nan_field = [](const double*, size_t count, double* values) {
    for (size_t i = 0; i < count; ++i) values[i] = std::nan("");
  };
  EXPECT_THROW(extract_isosurface(nan_field, box_options(1.0, 0.1)), std::invalid_argument);
}

}  // namespace
