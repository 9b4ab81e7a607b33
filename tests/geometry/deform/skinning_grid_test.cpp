// The skinning grid: blending and its backward, and trilinear grid LBS, against float64 host code.
#include <gtest/gtest.h>

#include <random>

#include "geometry/deform/skinning_grid.hpp"
#include "tests/support/grad_check.hpp"
#include "tests/geometry/deform/grid_reference.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

GridSpec small_spec() {
  GridSpec s;
  s.lo = Eigen::Vector3f(-1.0f, -0.5f, -0.25f);
  s.hi = Eigen::Vector3f(1.0f, 1.5f, 0.5f);
  s.nx = 7;
  s.ny = 6;
  s.nz = 5;
  return s;
}

TEST(SkinningGrid, BlendAndItsBackwardMatchTheHost) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const auto spec = small_spec();
  const size_t V = spec.nodes(), J = 5;
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-1, 1), pos(0.05, 1);
  std::vector<double> W(V * J), T(12 * J), G(12 * V);
  for (auto& v : W) v = pos(rng);
  for (auto& v : T) v = u(rng);
  for (auto& v : G) v = u(rng);
  SkinningGrid grid(ctx, spec, J);
  grid.set_weights(std::vector<float>(W.begin(), W.end()));
  ocl::Buffer<float> dT(ctx, std::vector<float>(T.begin(), T.end()), "T"),
      dG(ctx, std::vector<float>(G.begin(), G.end()), "dL/dA"), gW(ctx, V * J, "dL/dW");
  grid.transforms().poison(q);
  gW.poison(q);
  grid.blend(dT);
  grid.blend_backward(dG, dT, gW);
  const auto A = grid.transforms().download(q);
  for (size_t v = 0; v < V; ++v)
    for (int e = 0; e < 12; ++e) {
      double want = 0;
      for (size_t j = 0; j < J; ++j) want += W[v * J + j] * T[12 * j + e];
      ASSERT_NEAR(A[12 * v + e], want, 1e-5 * (1 + std::fabs(want)));
    }
  auto loss = [&](const std::vector<double>& w) {
    double l = 0;
    for (size_t v = 0; v < V; ++v)
      for (int e = 0; e < 12; ++e) {
        double a = 0;
        for (size_t j = 0; j < J; ++j) a += w[v * J + j] * T[12 * j + e];
        l += G[12 * v + e] * a;
      }
    return l;
  };
  EXPECT_EQ(test::gradient_mismatches(gW.download(q), test::finite_difference(loss, W), 1e-3, 1e-5, "dL/dW"),
            0u);
}

TEST(SkinningGrid, TrilinearLbsMatchesTheHost) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const auto spec = small_spec();
  const size_t V = spec.nodes();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  test::HostGrid host{spec, std::vector<double>(12 * V)};
  for (auto& v : host.A) v = 0.3 * u(rng);
  for (size_t v = 0; v < V; ++v) host.A[12 * v] += 1, host.A[12 * v + 5] += 1, host.A[12 * v + 10] += 1;
  SkinningGrid grid(ctx, spec, 1);
  grid.transforms().upload(q, std::vector<float>(host.A.begin(), host.A.end()));
  // points inside, on the faces and outside the box
  const size_t n = 301;
  std::vector<float> x(3 * n);
  for (size_t i = 0; i < n; ++i) {
    x[3 * i] = float(1.3 * u(rng));
    x[3 * i + 1] = float(0.5 + 1.2 * u(rng));
    x[3 * i + 2] = float(0.125 + 0.5 * u(rng));
  }
  x[0] = spec.lo.x();
  x[3] = spec.hi.x();
  ocl::Buffer<float> dx(ctx, x, "x"), y(ctx, 3 * n, "y");
  y.poison(q);
  grid.forward(dx, n, y);
  const auto got = y.download(q);
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d want = host.eval(Eigen::Vector3d(x[3 * i], x[3 * i + 1], x[3 * i + 2]));
    for (int k = 0; k < 3; ++k) ASSERT_NEAR(got[3 * i + k], want[k], 2e-5) << "point " << i;
  }
}

}  // namespace
