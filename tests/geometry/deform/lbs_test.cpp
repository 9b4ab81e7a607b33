// LBS forward and backward on the device against float64 host references and finite differences.
#include <gtest/gtest.h>

#include <random>

#include "geometry/deform/lbs.hpp"
#include "tests/support/grad_check.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

struct LbsProblem {
  size_t n, J;
  std::vector<double> x, w, T, c;  // c: the loss L = sum c . y
};

LbsProblem make_problem(size_t n, size_t J, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1), pos(0.05, 1);
  LbsProblem p{n, J, {}, {}, {}, {}};
  for (size_t i = 0; i < 3 * n; ++i) p.x.push_back(u(rng));
  for (size_t i = 0; i < n; ++i) {
    double s = 0;
    std::vector<double> row(J);
    for (auto& v : row) s += (v = pos(rng));
    for (auto v : row) p.w.push_back(v / s);
  }
  for (size_t j = 0; j < 12 * J; ++j) p.T.push_back(u(rng) + ((j % 12) % 5 == 0 ? 1.0 : 0.0));
  for (size_t i = 0; i < 3 * n; ++i) p.c.push_back(u(rng));
  return p;
}

std::vector<double> host_lbs(const std::vector<double>& x, const std::vector<double>& w,
                             const std::vector<double>& T, size_t n, size_t J) {
  std::vector<double> y(3 * n, 0.0);
  for (size_t i = 0; i < n; ++i)
    for (size_t j = 0; j < J; ++j)
      for (int r = 0; r < 3; ++r)
        y[3 * i + r] += w[i * J + j] * (T[12 * j + 4 * r] * x[3 * i] + T[12 * j + 4 * r + 1] * x[3 * i + 1] +
                                        T[12 * j + 4 * r + 2] * x[3 * i + 2] + T[12 * j + 4 * r + 3]);
  return y;
}

double loss(const LbsProblem& p, const std::vector<double>& x, const std::vector<double>& w,
            const std::vector<double>& T) {
  const auto y = host_lbs(x, w, T, p.n, p.J);
  double l = 0;
  for (size_t i = 0; i < y.size(); ++i) l += p.c[i] * y[i];
  return l;
}

std::vector<float> to_float(const std::vector<double>& v) { return {v.begin(), v.end()}; }

// Runs forward + both backwards on the device; returns the number of mismatching gradient values.
size_t check_lbs(const LbsProblem& p, bool mutate, bool print) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  LinearBlendSkinning lbs(ctx, LbsOptions{mutate});
  ocl::Buffer<float> x(ctx, to_float(p.x), "x"), w(ctx, to_float(p.w), "w"), T(ctx, to_float(p.T), "T"),
      c(ctx, to_float(p.c), "dL/dy"), y(ctx, 3 * p.n, "y"), gx(ctx, 3 * p.n, "gx"), gw(ctx, p.n * p.J, "gw"),
      gT(ctx, 12 * p.J, "gT");
  for (auto* b : {&y, &gx, &gw, &gT}) b->poison(q);
  lbs.forward(x, w, T, p.n, p.J, y);
  lbs.backward_points(c, x, w, T, p.n, p.J, gx, gw);
  lbs.backward_transforms(c, x, w, p.n, p.J, gT);

  const auto want_y = host_lbs(p.x, p.w, p.T, p.n, p.J);
  const auto got_y = y.download(q);
  for (size_t i = 0; i < want_y.size(); ++i)
    EXPECT_NEAR(got_y[i], want_y[i], 2e-5 * (1 + std::fabs(want_y[i]))) << i;

  const auto fx =
      test::finite_difference([&](const std::vector<double>& v) { return loss(p, v, p.w, p.T); }, p.x);
  const auto fw =
      test::finite_difference([&](const std::vector<double>& v) { return loss(p, p.x, v, p.T); }, p.w);
  const auto fT =
      test::finite_difference([&](const std::vector<double>& v) { return loss(p, p.x, p.w, v); }, p.T);
  return test::gradient_mismatches(gx.download(q), fx, 1e-3, 1e-5, "dL/dx", print) +
         test::gradient_mismatches(gw.download(q), fw, 1e-3, 1e-5, "dL/dw", print) +
         test::gradient_mismatches(gT.download(q), fT, 1e-3, 2e-5 * double(p.n), "dL/dT", print);
}

TEST(Lbs, ForwardAndBackwardMatchFloat64FiniteDifferences) {
  for (auto [n, J] : {std::pair<size_t, size_t>{1, 1}, {37, 7}, {1031, 3}})
    EXPECT_EQ(check_lbs(make_problem(n, J, unsigned(n + J)), false, true), 0u) << "n=" << n << " J=" << J;
}

TEST(Lbs, ABrokenBackwardFailsTheCheck) {
  EXPECT_GT(check_lbs(make_problem(37, 7, 9), /*mutate=*/true, /*print=*/false), 0u);
}

TEST(Lbs, TransformGradientIsBitIdenticalAcrossRuns) {
  auto& ctx = test::context();
  const auto p = make_problem(5000, 9, 4);
  LinearBlendSkinning lbs(ctx);
  ocl::Buffer<float> x(ctx, to_float(p.x), "x"), w(ctx, to_float(p.w), "w"), c(ctx, to_float(p.c), "c"),
      g1(ctx, 12 * p.J, "g1"), g2(ctx, 12 * p.J, "g2");
  lbs.backward_transforms(c, x, w, p.n, p.J, g1);
  lbs.backward_transforms(c, x, w, p.n, p.J, g2);
  EXPECT_EQ(g1.download(ctx.queue()), g2.download(ctx.queue()));
}

}  // namespace
