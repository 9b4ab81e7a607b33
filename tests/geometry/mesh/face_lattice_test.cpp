// The per-face barycentric lattice (geometry/mesh/face_lattice.hpp): its point count on a closed
// mesh, shared nodes along edges and at vertices, exact reproduction of a linear function at any
// barycentrics (a wrong node numbering breaks it), convergence on a quadratic one, and the refusals.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>
#include <utility>

#include "geometry/mesh/analytic_meshes.hpp"
#include "geometry/mesh/face_lattice.hpp"

using namespace ctrlavatar::geometry;

namespace {

struct Sphere {
  Vertices x;
  Triangles t;
};

Sphere sphere() {
  const TriangleMesh m = uv_sphere(0.7, 7, 11);
  Sphere s;
  s.x.resize(static_cast<Eigen::Index>(m.vertex_count()), 3);
  for (size_t v = 0; v < m.vertex_count(); ++v)
    for (int k = 0; k < 3; ++k) s.x(static_cast<Eigen::Index>(v), k) = m.positions[3 * v + size_t(k)];
  s.t.resize(static_cast<Eigen::Index>(m.triangles.size() / 3), 3);
  for (size_t i = 0; i < m.triangles.size(); ++i)
    s.t(static_cast<Eigen::Index>(i / 3), static_cast<Eigen::Index>(i % 3)) =
        static_cast<int>(m.triangles[i]);
  return s;
}

size_t edge_count(const Triangles& t) {
  std::set<std::pair<int, int>> e;
  for (Eigen::Index f = 0; f < t.rows(); ++f)
    for (int k = 0; k < 3; ++k) e.insert(std::minmax(t(f, k), t(f, (k + 1) % 3)));
  return e.size();
}

// Values of g at every lattice point (3 channels).
template <class G>
std::vector<float> sample(const FaceLattice& l, const Vertices& p, G g) {
  std::vector<float> v(3 * l.points);
  for (size_t i = 0; i < l.points; ++i) {
    const Eigen::Vector3d c = g(Eigen::Vector3d(p.row(static_cast<Eigen::Index>(i)).transpose()));
    for (int k = 0; k < 3; ++k) v[3 * i + size_t(k)] = static_cast<float>(c[k]);
  }
  return v;
}

// The largest |interpolated − g| over random faces and barycentrics.
template <class G>
double worst_error(const FaceLattice& l, const Sphere& s, const std::vector<float>& values, G g) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double worst = 0;
  for (int i = 0; i < 2000; ++i) {
    const size_t f = static_cast<size_t>(rng() % static_cast<unsigned>(s.t.rows()));
    const double r1 = std::sqrt(u(rng)), r2 = u(rng);
    const Eigen::Vector3d b(1 - r1, r1 * (1 - r2), r1 * r2);
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) x += b[k] * s.x.row(s.t(static_cast<Eigen::Index>(f), k)).transpose();
    worst = std::max(worst, (l.interpolate(values, f, b) - g(x)).cwiseAbs().maxCoeff());
  }
  return worst;
}

}  // namespace

TEST(FaceLattice, CountsSharesAndPlacesItsPoints) {
  const Sphere s = sphere();
  const size_t V = static_cast<size_t>(s.x.rows()), F = static_cast<size_t>(s.t.rows()), E = edge_count(s.t);
  for (int N : {1, 2, 3, 5}) {
    const FaceLattice l = face_lattice(s.t, V, N);
    EXPECT_EQ(l.points, V + E * size_t(N - 1) + F * size_t((N - 1) * (N - 2) / 2)) << "order " << N;
    EXPECT_EQ(l.per_face, size_t((N + 1) * (N + 2) / 2));
    const Vertices p = lattice_positions(l, s.x, s.t);
    // Every node of every face is the point at that node's barycentrics on that face: edge points
    // shared with the neighbour (numbered from the lower vertex) land where this face puts them.
    double worst = 0;
    std::vector<int> used(l.points, 0);
    for (Eigen::Index f = 0; f < s.t.rows(); ++f)
      for (int i = 0; i <= N; ++i)
        for (int j = 0; i + j <= N; ++j) {
          const uint32_t q = l.node_point[static_cast<size_t>(f) * l.per_face + FaceLattice::node(N, i, j)];
          ASSERT_LT(q, l.points);
          ++used[q];
          const Eigen::RowVector3d want = (1.0 - double(i + j) / N) * s.x.row(s.t(f, 0)) +
                                          double(i) / N * s.x.row(s.t(f, 1)) +
                                          double(j) / N * s.x.row(s.t(f, 2));
          worst = std::max(worst, (p.row(q) - want).norm());
        }
    EXPECT_LT(worst, 1e-12) << "order " << N;
    for (size_t q = 0; q < l.points; ++q) EXPECT_GT(used[q], 0) << "point " << q << " is on no face";
    // The corners are the vertices themselves.
    EXPECT_EQ(l.node_point[FaceLattice::node(N, N, 0)], static_cast<uint32_t>(s.t(0, 1)));
    EXPECT_EQ(l.node_point[FaceLattice::node(N, 0, N)], static_cast<uint32_t>(s.t(0, 2)));
  }
}

TEST(FaceLattice, InterpolationIsExactForLinearColoursAndConvergesOnCurvedOnes) {
  const Sphere s = sphere();
  const auto linear = [](const Eigen::Vector3d& x) {
    return Eigen::Vector3d(0.5 + 0.3 * x[0] - 0.2 * x[2], 0.4 + 0.25 * x[1], 0.6 - 0.1 * x[0] + 0.35 * x[1]);
  };
  const auto curved = [](const Eigen::Vector3d& x) {
    return Eigen::Vector3d(0.5 + 0.5 * std::sin(9 * x[0]), 0.5 + 0.4 * x[1] * x[1],
                           0.5 + 0.5 * std::cos(7 * x[2]));
  };
  double previous = 1e9;
  for (int N : {1, 2, 4, 8}) {
    const FaceLattice l = face_lattice(s.t, static_cast<size_t>(s.x.rows()), N);
    const Vertices p = lattice_positions(l, s.x, s.t);
    EXPECT_LT(worst_error(l, s, sample(l, p, linear), linear), 1e-6) << "order " << N;
    const double e = worst_error(l, s, sample(l, p, curved), curved);
    std::printf("order %d: worst error on the curved colours %.5f\n", N, e);
    // Linear interpolation: the error falls as 1/N² (measured 2.6× from order 1 to 2, where the
    // faces are still coarse for the colours, then 4.0× per doubling).
    EXPECT_LT(e, previous / 2.5) << "order " << N;
    previous = e;
  }
  // At a node the value is that node's, exactly.
  const FaceLattice l = face_lattice(s.t, static_cast<size_t>(s.x.rows()), 3);
  std::vector<float> values(3 * l.points);
  for (size_t i = 0; i < values.size(); ++i) values[i] = static_cast<float>(i % 97) / 97.0f;
  for (int i = 0; i <= 3; ++i)
    for (int j = 0; i + j <= 3; ++j) {
      const uint32_t q = l.node_point[5 * l.per_face + FaceLattice::node(3, i, j)];
      const Eigen::Vector3d got =
          l.interpolate(values, 5, Eigen::Vector3d(1 - (i + j) / 3.0, i / 3.0, j / 3.0));
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(got[c], values[3 * q + size_t(c)], 1e-6) << i << "," << j;
    }
}

TEST(FaceLattice, RefusesBadOrdersIndicesAndSizes) {
  const Sphere s = sphere();
  const size_t V = static_cast<size_t>(s.x.rows());
  EXPECT_THROW(face_lattice(s.t, V, 0), std::invalid_argument);
  EXPECT_THROW(face_lattice(s.t, V, 65), std::invalid_argument);
  Triangles bad = s.t;
  bad(3, 1) = static_cast<int>(V);
  EXPECT_THROW(face_lattice(bad, V, 2), std::invalid_argument);
  bad(3, 1) = -1;
  EXPECT_THROW(face_lattice(bad, V, 2), std::invalid_argument);
  const FaceLattice l = face_lattice(s.t, V, 2);
  EXPECT_THROW(lattice_positions(l, s.x.topRows(3), s.t), std::invalid_argument);
}
