// Exact point-to-triangle distances: the closest point against dense sampling of the triangle, the
// tree against the brute-force minimum over every triangle (same bits), the capped grid search
// against the tree, and the device's float32 traversal against the host's float64 within a stated
// bound, with chunk tails, poisoned outputs and bit-identical reruns.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <random>

#include "geometry/mesh/analytic_meshes.hpp"
#include "geometry/mesh/mesh_distance.hpp"
#include "geometry/mesh/metrics.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

Vertices random_points(size_t n, double lo, double hi, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(lo, hi);
  Vertices p(static_cast<Eigen::Index>(n), 3);
  for (Eigen::Index i = 0; i < p.rows(); ++i) p.row(i) << u(rng), u(rng), u(rng);
  return p;
}

}  // namespace

// Known answers in each Voronoi region of the triangle (0,0,0), (1,0,0), (0,1,0).
TEST(MeshDistance, ClosestPointInEveryRegion) {
  const Eigen::Vector3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  struct Case {
    Eigen::Vector3d p, want;
  };
  const Case cases[] = {{{0.2, 0.3, 0.5}, {0.2, 0.3, 0}},  // face
                        {{-1, -2, 0.1}, {0, 0, 0}},        // vertex a
                        {{3, -0.5, -1}, {1, 0, 0}},        // vertex b
                        {{-0.2, 4, 2}, {0, 1, 0}},         // vertex c
                        {{0.5, -1, 0.3}, {0.5, 0, 0}},     // edge ab
                        {{-1, 0.25, 0}, {0, 0.25, 0}},     // edge ac
                        {{1, 1, 0.7}, {0.5, 0.5, 0}}};     // edge bc
  for (const auto& k : cases) {
    EXPECT_LT((closest_point_on_triangle(k.p, a, b, c) - k.want).norm(), 1e-15) << k.p.transpose();
    EXPECT_NEAR(point_triangle_distance(k.p, a, b, c), (k.p - k.want).norm(), 1e-15);
  }
}

// On random triangles no point of a dense barycentric lattice (edges included) is nearer than the
// closest point, and the closest point lies in the triangle.
TEST(MeshDistance, ClosestPointBeatsDenseSampling) {
  const Vertices r = random_points(4 * 300, -1, 1, 3);
  for (Eigen::Index i = 0; i < 300; ++i) {
    const Eigen::Vector3d p = r.row(4 * i), a = r.row(4 * i + 1), b = r.row(4 * i + 2), c = r.row(4 * i + 3);
    const Eigen::Vector3d x = closest_point_on_triangle(p, a, b, c);
    const Eigen::Vector3d n = (b - a).cross(c - a);
    EXPECT_LT(std::abs((x - a).dot(n)), 1e-12 * n.norm()) << "in the plane";
    const double d = (p - x).norm();
    const int m = 60;
    for (int u = 0; u <= m; ++u)
      for (int v = 0; u + v <= m; ++v) {
        const Eigen::Vector3d y = a + (b - a) * (double(u) / m) + (c - a) * (double(v) / m);
        ASSERT_LE(d, (p - y).norm() + 1e-12) << "triangle " << i;
      }
  }
}

// The tree is exact: the same bits as the minimum over every triangle, near and far from the mesh.
TEST(MeshDistance, TreeEqualsBruteForce) {
  const TriangleMesh m = torus(0.6, 0.2, 40, 20);
  const Vertices v = mesh_vertices(m);
  const Triangles t = mesh_triangles(m);
  const TriangleTree tree(v, t, 3);
  const Vertices q = random_points(1500, -1.5, 1.5, 7);
  const ClosestHits h = tree.closest(q);
  for (Eigen::Index i = 0; i < q.rows(); ++i) {
    double best = INFINITY;
    for (Eigen::Index f = 0; f < t.rows(); ++f)
      best =
          std::min(best, point_triangle_distance(q.row(i), v.row(t(f, 0)), v.row(t(f, 1)), v.row(t(f, 2))));
    const auto k = static_cast<size_t>(i);
    ASSERT_EQ(h.distance[k], best) << "query " << i;
    ASSERT_EQ(point_triangle_distance(q.row(i), v.row(t(h.triangle[k], 0)), v.row(t(h.triangle[k], 1)),
                                      v.row(t(h.triangle[k], 2))),
              best);
    ASSERT_LT((Eigen::Vector3d(q.row(i)) - Eigen::Vector3d(h.point.row(i))).norm() - best, 1e-15);
  }
  EXPECT_GT(tree.node_count(), 100u);
}

// The capped grid search (the synthetic subjects' measure) agrees with the tree below the cap.
TEST(MeshDistance, CappedGridAgreesWithTree) {
  const TriangleMesh m = uv_sphere(0.5, 16, 32);
  const Vertices v = mesh_vertices(m);
  const Triangles t = mesh_triangles(m);
  const Vertices q = random_points(800, -0.8, 0.8, 11);
  const double cap = 0.15;
  const auto grid = distance_to_mesh(q, v, t, cap);
  const auto tree = TriangleTree(v, t).closest(q);
  int below = 0;
  for (size_t i = 0; i < grid.size(); ++i) {
    EXPECT_EQ(grid[i], std::min(cap, tree.distance[i])) << "query " << i;
    below += tree.distance[i] < cap;
  }
  EXPECT_GT(below, 100);
  EXPECT_LT(below, 700);
}

TEST(MeshDistance, BadMeshesAreRefused) {
  Vertices v(3, 3);
  v << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  Triangles none(0, 3), bad(1, 3);
  bad << 0, 1, 3;
  EXPECT_THROW(TriangleTree(v, none), std::invalid_argument);
  EXPECT_THROW(TriangleTree(v, bad), std::invalid_argument);
}

// The device in float32 against the host in float64. Coordinates within 1.5 m of the origin:
// float32 rounds each coordinate by ≤ 9e-8 m, and the closest point's arithmetic adds a few ulps,
// so |d_device − d_host| ≤ 2e-6 m (2 µm, 0.002 mm) is the bound; the triangle the device picks is
// within the same bound of the host's best. Chunks of 997 over 2500 queries test the tails.
TEST(MeshDistance, DeviceMatchesHostFloat64) {
  auto& ctx = test::context();
  const TriangleMesh m = torus(0.6, 0.2, 48, 24);
  const Vertices v = mesh_vertices(m);
  const Triangles t = mesh_triangles(m);
  const TriangleTree tree(v, t);
  DeviceTriangleTree device(ctx, tree);
  Vertices q = random_points(2500, -1.2, 1.2, 5);
  // A third of the queries within 1 mm of the surface, where neighbouring triangles compete.
  const ClosestHits on = tree.closest(q);
  for (Eigen::Index i = 0; i < q.rows(); i += 3)
    q.row(i) = on.point.row(i) + 1e-3 * (q.row(i) - on.point.row(i)).normalized();
  const ClosestHits host = tree.closest(q);
  const ClosestHits dev = device.closest(q, 997);
  double worst = 0;
  for (size_t i = 0; i < host.distance.size(); ++i) {
    ASSERT_TRUE(std::isfinite(dev.distance[i])) << "query " << i << " was not written";
    ASSERT_GE(dev.triangle[i], 0);
    worst = std::max(worst, std::abs(dev.distance[i] - host.distance[i]));
    const auto f = dev.triangle[i];
    const auto r = static_cast<Eigen::Index>(i);
    EXPECT_LE(
        point_triangle_distance(q.row(r), v.row(t(f, 0)), v.row(t(f, 1)), v.row(t(f, 2))) - host.distance[i],
        2e-6);
    EXPECT_LE((dev.point.row(r) - host.point.row(r)).norm(), 1e-3) << "query " << i;
  }
  EXPECT_LE(worst, 2e-6);
  // The hash lets runs under POCL_MAX_PTHREAD_COUNT=1 and =2 be compared by eye.
  uint64_t hash = 1469598103934665603ull;
  for (double x : dev.distance) hash = (hash ^ std::hash<double>{}(x)) * 1099511628211ull;
  std::printf(
      "device vs host float64: worst |d| difference %.3g m over %zu queries; device result hash %016llx\n",
      worst, host.distance.size(), static_cast<unsigned long long>(hash));
  // Bit-identical reruns, in one chunk or in many.
  const ClosestHits again = device.closest(q);
  for (size_t i = 0; i < host.distance.size(); ++i) {
    ASSERT_EQ(again.distance[i], dev.distance[i]);
    ASSERT_EQ(again.triangle[i], dev.triangle[i]);
  }
}
