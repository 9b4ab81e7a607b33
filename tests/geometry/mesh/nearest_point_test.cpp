// Nearest points (geometry/mesh/nearest_point.hpp): the grid search gives the brute-force kernel's
// bits (index and squared distance) on point sets a uniform grid finds hard — a thin shell, tight
// clusters with empty space between them, duplicated points (ties: the lowest index), a flat
// plane, a single point — with queries inside, on and far outside the points' box; both agree with
// a float64 host search; a grid that stops searching at its first non-empty shell (a mutation)
// is caught.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "geometry/mesh/nearest_point.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using geometry::NearestSearch;

namespace {

std::vector<float> shell(size_t n, unsigned seed) {  // a body-sized ellipsoid's surface, 1 mm noise
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<float> p;
  for (size_t i = 0; i < n; ++i) {
    float v[3] = {g(rng), g(rng), g(rng)};
    const float len = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    const float r[3] = {0.3f, 0.9f, 0.15f};
    for (int a = 0; a < 3; ++a) p.push_back(v[a] / len * r[a] + 0.001f * g(rng) + (a == 1 ? 0.9f : 0.0f));
  }
  return p;
}

std::vector<float> clusters(size_t n, unsigned seed) {  // 5 tight clusters far apart, with duplicates
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0.0f, 0.002f);
  const float centres[5][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1.5f, 0}, {0.3f, 0.2f, 0.8f}, {-0.7f, 0.4f, -0.2f}};
  std::vector<float> p;
  for (size_t i = 0; i < n; ++i) {
    if (i % 7 == 6) {  // a copy of an earlier point: equal distances, the lower index must win
      const size_t j = (i * 31) % i;
      for (int a = 0; a < 3; ++a) p.push_back(p[3 * j + a]);
      continue;
    }
    const auto& c = centres[i % 5];
    for (int a = 0; a < 3; ++a) p.push_back(c[a] + g(rng));
  }
  return p;
}

std::vector<float> plane(size_t n, unsigned seed) {  // z = 0.25 exactly
  std::vector<float> p = test::random_floats(3 * n, seed, -0.5f, 0.5f);
  for (size_t i = 0; i < n; ++i) p[3 * i + 2] = 0.25f;
  return p;
}

std::vector<float> queries(size_t n, unsigned seed) {  // mostly near, some far outside the box
  std::vector<float> q = test::random_floats(3 * n, seed, -1.2f, 2.2f);
  for (size_t i = 0; i < n; i += 10)
    for (int a = 0; a < 3; ++a) q[3 * i + a] *= 8.0f;
  return q;
}

// The float64 search: the smallest distance, and the lowest index that has it within rounding.
void expect_nearest(const std::vector<float>& q, const std::vector<float>& p,
                    const geometry::NearestResult& r) {
  const size_t nq = q.size() / 3, np = p.size() / 3;
  ASSERT_EQ(r.index.size(), nq);
  for (size_t i = 0; i < nq; ++i) {
    double best = std::numeric_limits<double>::infinity();
    for (size_t j = 0; j < np; ++j) {
      double d2 = 0;
      for (int a = 0; a < 3; ++a) d2 += std::pow(double(p[3 * j + a]) - double(q[3 * i + a]), 2);
      best = std::min(best, d2);
    }
    ASSERT_GE(r.index[i], 0);
    double got = 0;
    for (int a = 0; a < 3; ++a)
      got += std::pow(double(p[3 * size_t(r.index[i]) + a]) - double(q[3 * i + a]), 2);
    ASSERT_LE(std::sqrt(got) - std::sqrt(best), 1e-6) << "query " << i;
    ASSERT_NEAR(r.distance2[i], got, 1e-6 * (got + 1e-6)) << "query " << i;
  }
}

size_t differences(const geometry::NearestResult& a, const geometry::NearestResult& b) {
  size_t n = 0;
  for (size_t i = 0; i < a.index.size(); ++i)
    n += a.index[i] != b.index[i] || std::memcmp(&a.distance2[i], &b.distance2[i], sizeof(float)) != 0;
  return n;
}

}  // namespace

TEST(NearestPoints, GridGivesTheBruteForceBits) {
  auto& ctx = test::context();
  const std::vector<float> q = queries(3000, 5);
  struct Case {
    const char* name;
    std::vector<float> points;
  };
  const Case cases[] = {{"shell", shell(20000, 1)},
                        {"clusters", clusters(5000, 2)},
                        {"plane", plane(4000, 3)},
                        {"one point", {0.1f, 0.2f, 0.3f}}};
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const auto brute = geometry::nearest_points(ctx, q, c.points, NearestSearch::kBruteForce);
    const auto grid = geometry::nearest_points(ctx, q, c.points, NearestSearch::kGrid);
    EXPECT_EQ(differences(brute, grid), 0u);
    expect_nearest(q, c.points, grid);
  }
}

TEST(NearestPoints, QueriesOnThePointsFindThemselves) {
  auto& ctx = test::context();
  const std::vector<float> p = clusters(3000, 9);
  const auto r = geometry::nearest_points(ctx, p, p, NearestSearch::kGrid);
  for (size_t i = 0; i < p.size() / 3; ++i) {
    EXPECT_EQ(r.distance2[i], 0.0f);
    // A duplicate finds the earlier copy: the lowest index at distance 0.
    for (size_t j = 0; j < size_t(r.index[i]); ++j)
      ASSERT_FALSE(p[3 * j] == p[3 * i] && p[3 * j + 1] == p[3 * i + 1] && p[3 * j + 2] == p[3 * i + 2])
          << "vertex " << i << " found " << r.index[i] << ", but " << j << " is the same point";
  }
}

TEST(NearestPoints, MutatedStoppingRuleIsCaught) {
  auto& ctx = test::context();
  const std::vector<float> q = queries(3000, 5), p = shell(20000, 1);
  const auto brute = geometry::nearest_points(ctx, q, p, NearestSearch::kBruteForce);
  const auto mutated =
      geometry::nearest_points(ctx, q, p, NearestSearch::kGrid, "-DCTRLAVATAR_MUTATE_NEAREST_STOP=1");
  EXPECT_GT(differences(brute, mutated), 30u);
}
