// Inside/outside labels by generalised winding numbers: exact answers on closed analytic meshes
// (sphere, torus), stable answers on a mesh with holes, the tree against the exact sum on random
// points (a real body mesh: tests/geometry/dataset/point_sampling_test.cpp).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <Eigen/Core>

#include "geometry/mesh/analytic_meshes.hpp"
#include "geometry/mesh/winding_number.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

std::vector<float> random_points(size_t n, double extent, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-float(extent), float(extent));
  std::vector<float> p(3 * n);
  for (auto& v : p) v = u(rng);
  return p;
}

TEST(WindingNumber, SphereIsOneInsideAndZeroOutside) {
  auto& ctx = test::context();
  WindingNumbers wn(ctx, uv_sphere(1.0, 40, 80));
  const auto q = random_points(4000, 1.6, 1);
  const auto exact = wn.evaluate_exact(q), tree = wn.evaluate(q);
  size_t tested = 0;
  for (size_t i = 0; i < exact.size(); ++i) {
    const double r =
        std::sqrt(q[3 * i] * q[3 * i] + q[3 * i + 1] * q[3 * i + 1] + q[3 * i + 2] * q[3 * i + 2]);
    if (std::fabs(r - 1) < 0.03) continue;  // the polygon differs from the sphere there
    ++tested;
    const double want = r < 1 ? 1.0 : 0.0;
    ASSERT_NEAR(exact[i], want, 2e-3) << "r = " << r;
    ASSERT_NEAR(tree[i], want, 2e-2) << "r = " << r;
  }
  EXPECT_GT(tested, 3000u);
}

TEST(WindingNumber, TorusHoleIsOutside) {
  auto& ctx = test::context();
  WindingNumbers wn(ctx, torus(1.0, 0.3, 96, 32));
  const auto q = random_points(4000, 1.5, 2);
  const auto exact = wn.evaluate_exact(q), tree = wn.evaluate(q);
  size_t inside = 0;
  for (size_t i = 0; i < exact.size(); ++i) {
    const double x = q[3 * i], y = q[3 * i + 1], z = q[3 * i + 2];
    const double ring = std::sqrt(x * x + y * y) - 1.0, d = std::sqrt(ring * ring + z * z);
    if (std::fabs(d - 0.3) < 0.03) continue;
    const double want = d < 0.3 ? 1.0 : 0.0;
    inside += d < 0.3;
    ASSERT_NEAR(exact[i], want, 3e-3) << x << " " << y << " " << z;
    ASSERT_NEAR(tree[i], want, 2e-2) << x << " " << y << " " << z;
  }
  EXPECT_GT(inside, 100u);
  const auto centre = wn.evaluate_exact({0, 0, 0});  // the hole
  EXPECT_NEAR(centre[0], 0.0, 1e-3);
}

TEST(WindingNumber, LabelsSurviveSmallHoles) {
  auto& ctx = test::context();
  auto m = uv_sphere(1.0, 40, 80);
  // Cut three small holes (about 1.5% of the area): drop the triangles near three directions.
  const std::vector<Eigen::Vector3f> holes = {{1, 0, 0}, {0, -1, 0}, {0.577f, 0.577f, 0.577f}};
  std::vector<uint32_t> kept;
  size_t dropped = 0;
  for (size_t t = 0; t < m.triangle_count(); ++t) {
    Eigen::Vector3f c = Eigen::Vector3f::Zero();
    for (int k = 0; k < 3; ++k) c += Eigen::Vector3f(&m.positions[3 * m.triangles[3 * t + k]]);
    c /= 3;
    bool cut = false;
    for (const auto& h : holes) cut |= (c.normalized() - h.normalized()).norm() < 0.14f;
    if (cut) {
      ++dropped;
      continue;
    }
    kept.insert(kept.end(), &m.triangles[3 * t], &m.triangles[3 * t] + 3);
  }
  m.triangles = kept;
  ASSERT_GT(dropped, 20u);
  WindingNumbers wn(ctx, m);
  const auto q = random_points(3000, 1.6, 3);
  const auto w = wn.evaluate(q);
  const auto labels = inside_labels(w);
  for (size_t i = 0; i < w.size(); ++i) {
    const double r =
        std::sqrt(q[3 * i] * q[3 * i] + q[3 * i + 1] * q[3 * i + 1] + q[3 * i + 2] * q[3 * i + 2]);
    if (std::fabs(r - 1) < 0.1) continue;
    ASSERT_EQ(labels[i], r < 1 ? 1 : 0) << "r = " << r << ", w = " << w[i];
  }
}

TEST(WindingNumber, TreeAgreesWithTheExactSumEverywhere) {
  auto& ctx = test::context();
  WindingNumbers wn(ctx, torus(0.8, 0.35, 128, 48));
  EXPECT_GT(wn.node_count(), 1000u);
  const auto q = random_points(5000, 1.4, 4);
  const auto exact = wn.evaluate_exact(q), tree = wn.evaluate(q);
  size_t disagree = 0;
  double worst = 0;
  for (size_t i = 0; i < q.size() / 3; ++i) {
    worst = std::max(worst, double(std::fabs(exact[i] - tree[i])));
    disagree += (exact[i] > 0.5f) != (tree[i] > 0.5f);
  }
  EXPECT_LT(worst, 0.02);
  EXPECT_LE(disagree, 2u);
}

}  // namespace

#include <map>

namespace {

// V - E + F, and whether every edge is shared by exactly two faces in opposite directions.
std::pair<long, bool> euler_and_closed(const TriangleMesh& m) {
  std::map<std::pair<uint32_t, uint32_t>, int> directed;
  for (size_t f = 0; f < m.triangle_count(); ++f)
    for (int k = 0; k < 3; ++k)
      ++directed[{m.triangles[3 * f + size_t(k)], m.triangles[3 * f + size_t((k + 1) % 3)]}];
  bool closed = true;
  for (const auto& [e, n] : directed) closed &= n == 1 && directed.count({e.second, e.first}) == 1;
  const long edges = long(directed.size()) / 2;
  return {long(m.vertex_count()) - edges + long(m.triangle_count()), closed};
}

double signed_volume(const TriangleMesh& m) {
  double v = 0;
  for (size_t f = 0; f < m.triangle_count(); ++f) {
    const float* a = &m.positions[3 * m.triangles[3 * f]];
    const float* b = &m.positions[3 * m.triangles[3 * f + 1]];
    const float* c = &m.positions[3 * m.triangles[3 * f + 2]];
    v += (double(a[0]) * (double(b[1]) * c[2] - double(b[2]) * c[1]) -
          double(a[1]) * (double(b[0]) * c[2] - double(b[2]) * c[0]) +
          double(a[2]) * (double(b[0]) * c[1] - double(b[1]) * c[0])) /
         6.0;
  }
  return v;
}

TEST(AnalyticMeshes, AreClosedOutwardManifolds) {
  const auto s = uv_sphere(1.0, 12, 24);
  const auto [chi_s, closed_s] = euler_and_closed(s);
  EXPECT_TRUE(closed_s);
  EXPECT_EQ(chi_s, 2);
  EXPECT_NEAR(signed_volume(s), 4.0 / 3.0 * M_PI, 0.15);
  EXPECT_TRUE(degenerate_triangles(s).empty());
  const auto t = torus(1.0, 0.3, 24, 12);
  const auto [chi_t, closed_t] = euler_and_closed(t);
  EXPECT_TRUE(closed_t);
  EXPECT_EQ(chi_t, 0);
  EXPECT_NEAR(signed_volume(t), 2 * M_PI * M_PI * 1.0 * 0.09, 0.1);
}

}  // namespace
