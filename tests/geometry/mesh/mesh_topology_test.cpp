// Mesh facts on hand-made meshes with one known defect each, and self-intersections.
#include <gtest/gtest.h>

#include <stdexcept>

#include "geometry/mesh/isosurface.hpp"
#include "geometry/mesh/mesh_topology.hpp"
#include "tests/geometry/mesh/mesh_test_shapes.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;
using namespace ctrlavatar::test;

namespace {

// A closed, outward tetrahedron on vertices first..first+3.
Triangles tetrahedron(int first = 0) {
  Triangles t(4, 3);
  t << 0, 2, 1, 0, 1, 3, 1, 2, 3, 0, 3, 2;
  return t.array() + first;
}

Triangles stack(const Triangles& a, const Triangles& b) {
  Triangles t(a.rows() + b.rows(), 3);
  t << a, b;
  return t;
}

TEST(MeshTopology, ClosedTetrahedron) {
  const MeshTopology m = mesh_topology(tetrahedron());
  EXPECT_EQ(m.vertices, 4u);
  EXPECT_EQ(m.edges, 6u);
  EXPECT_EQ(m.triangles, 4u);
  EXPECT_EQ(m.components, 1u);
  EXPECT_EQ(m.euler_characteristic(), 2);
  EXPECT_TRUE(m.closed_manifold());
}

TEST(MeshTopology, MissingFaceLeavesThreeBoundaryEdges) {
  const Triangles open = tetrahedron().topRows(3);
  const MeshTopology m = mesh_topology(open);
  EXPECT_EQ(m.boundary_edges, 3u);
  EXPECT_EQ(m.non_manifold_edges, 0u);
  EXPECT_EQ(m.non_manifold_vertices, 0u);
  EXPECT_EQ(m.euler_characteristic(), 1);
  EXPECT_FALSE(m.closed_manifold());
}

TEST(MeshTopology, ThreeTrianglesOnOneEdgeIsANonManifoldEdge) {
  Triangles t(3, 3);
  t << 0, 1, 2, 1, 0, 3, 0, 1, 4;
  const MeshTopology m = mesh_topology(t);
  EXPECT_EQ(m.non_manifold_edges, 1u);
  EXPECT_EQ(m.boundary_edges, 6u);
  EXPECT_EQ(m.edges, 7u);
  EXPECT_EQ(m.components, 1u);
  EXPECT_FALSE(m.closed_manifold());
}

TEST(MeshTopology, TwoConesTouchingAtAVertexIsABowTie) {
  // Two tetrahedra sharing vertex 3 only.
  Triangles second = tetrahedron(3);
  const MeshTopology m = mesh_topology(stack(tetrahedron(), second));
  EXPECT_EQ(m.vertices, 7u);
  EXPECT_EQ(m.non_manifold_vertices, 1u);
  EXPECT_EQ(m.non_manifold_edges, 0u);
  EXPECT_EQ(m.boundary_edges, 0u);
  EXPECT_EQ(m.components, 2u);  // components are joined by edges, not vertices
  EXPECT_EQ(m.euler_characteristic(), 3);
  EXPECT_FALSE(m.closed_manifold());
}

TEST(MeshTopology, AFlippedFaceOrAFlippedDuplicateIsNonManifold) {
  Triangles flipped = tetrahedron();
  std::swap(flipped(2, 1), flipped(2, 2));
  const MeshTopology f = mesh_topology(flipped);
  EXPECT_EQ(f.non_manifold_edges, 3u);  // each of its edges now runs twice the same way
  EXPECT_EQ(f.boundary_edges, 0u);
  EXPECT_FALSE(f.closed_manifold());

  Triangles duplicate(1, 3);
  duplicate << 1, 3, 2;  // face 2 reversed, added again
  const MeshTopology d = mesh_topology(stack(tetrahedron(), duplicate));
  EXPECT_EQ(d.non_manifold_edges, 3u);
  EXPECT_EQ(d.triangles, 5u);
  EXPECT_FALSE(d.closed_manifold());
}

TEST(MeshTopology, ComponentsOverKeptTriangles) {
  const Triangles two = stack(tetrahedron(), tetrahedron(10));
  int count = 0;
  std::vector<int> all = triangle_components(two, std::vector<bool>(8, true), count);
  EXPECT_EQ(count, 2);
  EXPECT_EQ(all, (std::vector<int>{0, 0, 0, 0, 1, 1, 1, 1}));
  // Dropping the first tetrahedron's faces 0 and 2 leaves faces 1 and 3 joined by edge 0-3.
  std::vector<bool> keep = {false, true, false, true, false, false, false, false};
  std::vector<int> some = triangle_components(two, keep, count);
  EXPECT_EQ(count, 1);
  EXPECT_EQ(some, (std::vector<int>{-1, 0, -1, 0, -1, -1, -1, -1}));
  // Three faces of the first (joined through edges 0-1 and 1-3) and one face of the second.
  keep = {true, true, true, false, true, false, false, false};
  triangle_components(two, keep, count);
  EXPECT_EQ(count, 2);
  EXPECT_THROW(triangle_components(two, std::vector<bool>(3, true), count), std::invalid_argument);
}

Vertices points(std::initializer_list<double> xyz) {
  Vertices v(static_cast<Eigen::Index>(xyz.size() / 3), 3);
  Eigen::Index i = 0;
  for (double c : xyz) v(i / 3, i % 3) = c, ++i;
  return v;
}

TEST(SelfIntersections, CrossingTrianglesAreFoundTouchingNeighboursAreNot) {
  // Triangle 0 in z = 0; triangle 1 stands through its middle.
  const Vertices crossing =
      points({0, 0, 0, 1, 0, 0, 0, 1, 0, 0.2, 0.2, -0.5, 0.3, 0.3, 0.5, 0.25, 0.2, 0.5});
  Triangles t(2, 3);
  t << 0, 1, 2, 3, 4, 5;
  EXPECT_EQ(count_self_intersections(crossing, t), 1u);

  // The same standing triangle lifted clear of the first: no intersection.
  Vertices apart = crossing;
  apart.col(2).tail(3).array() += 0.6;
  EXPECT_EQ(count_self_intersections(apart, t), 0u);

  // Two triangles sharing vertex 0, folded so that they touch only there: not counted.
  const Vertices fan = points({0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 1});
  Triangles shared(2, 3);
  shared << 0, 1, 2, 0, 3, 4;
  EXPECT_EQ(count_self_intersections(fan, shared), 0u);

  // Coplanar overlapping triangles (no shared vertex).
  const Vertices flat = points({0, 0, 0, 1, 0, 0, 0, 1, 0, 0.2, 0.2, 0, 1.2, 0.2, 0, 0.2, 1.2, 0});
  EXPECT_EQ(count_self_intersections(flat, t), 1u);

  // Coplanar but disjoint (a small gap), in a tilted plane where rounding makes the plane
  // distances tiny but not zero: not an intersection (the strips of a generated cylinder).
  const Eigen::Matrix3d tilt = (Eigen::AngleAxisd(0.7, Point(1, 2, 3).normalized())).toRotationMatrix();
  Vertices strip = points({0, 0, 0, 1, 0, 0, 0, 1, 0, 1.001, 0.001, 0, 1.001, 1.0, 0, 0.002, 1.0, 0});
  strip = (strip * tilt.transpose()).eval();
  EXPECT_EQ(count_self_intersections(strip, t), 0u);
  // Moved across the gap into the first triangle they are found.
  strip.row(5) = ((Point(0.2, 0.3, 0)).transpose() * tilt.transpose());
  EXPECT_EQ(count_self_intersections(strip, t), 1u);
}

TEST(SelfIntersections, SphereHasNoneUntilAVertexIsPushedThrough) {
  const double R = 0.5;
  IsosurfaceOptions o;
  o.lower = Point::Constant(-0.6);
  o.upper = Point::Constant(0.6);
  o.cell_size = 0.015;
  const IsosurfaceMesh sphere = extract_isosurface(batched(sphere_sdf(Point::Zero(), R)), o);
  ASSERT_GT(sphere.triangles.rows(), 30000);  // the broad phase at a realistic size
  EXPECT_EQ(count_self_intersections(sphere.vertices, sphere.triangles), 0u);

  // Push the vertex nearest +x through to beyond -x.
  Eigen::Index top = 0;
  sphere.vertices.col(0).maxCoeff(&top);
  Vertices pushed = sphere.vertices;
  pushed.row(top) = Point(-1.1 * R, pushed(top, 1), pushed(top, 2));
  const size_t pairs = count_self_intersections(pushed, sphere.triangles);
  EXPECT_GT(pairs, 0u);
  EXPECT_EQ(count_self_intersections(pushed, sphere.triangles, 2), 2u);  // stops at max_pairs
}

}  // namespace
