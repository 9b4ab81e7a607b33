// Every op of nn/ against central finite differences of its float64 host reference
// (tests/nn/reference.hpp): random inputs away from zero, odd sizes (every 64-wide launch has a
// tail), outputs poisoned with NaN before the checked run, gradients accumulated onto nonzero
// values, value and tangent slabs together. Then the mutation tests: a deliberately wrong
// backward makes the same checks fail.
#include <gtest/gtest.h>

#include <filesystem>

#include <limits>

#include <cmath>
#include <fstream>

#include "host/base/errors.hpp"
#include "host/ocl/cl_error.hpp"
#include "nn/hierarchical_softmax.hpp"
#include "nn/jacobian.hpp"
#include "nn/kernels.hpp"
#include "nn/layers.hpp"
#include "nn/loss.hpp"
#include "nn/mlp.hpp"
#include "tests/nn/reference.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::nnref;

namespace {

struct MutationGuard {
  explicit MutationGuard(nn::Mutation m) { nn::set_mutation(m); }
  ~MutationGuard() { nn::set_mutation(nn::Mutation::None); }
};

std::vector<double> slice(const std::vector<double>& v, size_t begin, size_t count) {
  return {v.begin() + long(begin), v.begin() + long(begin + count)};
}

// ---- Linear ---------------------------------------------------------------------------------
struct LinearCase {
  size_t in, out, points, slabs;
  bool bias, weight_norm;
};

std::pair<Check, Check> check_linear(const LinearCase& c, unsigned seed) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  nn::ParameterStore store;
  nn::Linear lin(ctx, store, "lin", c.in, c.out, c.bias, c.weight_norm);
  store.allocate(ctx);
  const auto params = test::random_floats(store.size(), seed, -1.0f, 1.0f);
  const auto grads0 = test::random_floats(store.size(), seed + 1, -1.0f, 1.0f);
  store.upload_params(q, params);
  nn::Tensor x(ctx, test::random_floats(c.points * c.in * c.slabs, seed + 2), c.points, c.in, c.slabs, "x");
  const auto r = test::random_floats(c.points * c.out * c.slabs, seed + 3);
  nn::Tensor dy(ctx, r, c.points, c.out, c.slabs, "dy");

  // A first run allocates the module's tensors; poison them, then the checked run.
  poison(lin.forward(ctx, x));
  poison(lin.backward(ctx, dy));
  store.grads().upload(q, grads0);
  const auto y = lin.forward(ctx, x).download(q);
  const auto dx = lin.backward(ctx, dy).download(q);
  const auto g = store.download_grads(q);

  // vars = params ++ x
  std::vector<double> vars = to_double(params);
  const size_t np = vars.size();
  for (float v : x.download(q)) vars.push_back(v);
  const auto rd = to_double(r);
  auto host = [&]() {
    HT xin(c.points, c.in, c.slabs);
    std::copy(vars.begin() + long(np), vars.end(), xin.v.begin());
    std::vector<double> W;
    size_t at = 0;
    if (c.weight_norm) {
      W = weight_norm(&vars[0], &vars[c.in * c.out], c.in, c.out);
      at = c.in * c.out + c.out;
    } else {
      W.assign(vars.begin(), vars.begin() + long(c.in * c.out));
      at = c.in * c.out;
    }
    return linear(xin, W.data(), c.bias ? &vars[at] : nullptr, c.out);
  };
  // Forward value against the reference.
  const HT yref = host();
  for (size_t i = 0; i < y.size(); ++i) EXPECT_NEAR(y[i], yref.v[i], 1e-5 * (1 + std::fabs(yref.v[i]))) << i;
  auto fd = finite_differences(vars, 0, vars.size(), [&] { return dot(host(), rd); });
  std::vector<double> dparams(np);
  for (size_t i = 0; i < np; ++i) dparams[i] = double(g[i]) - double(grads0[i]);
  return {compare(dparams, slice(fd, 0, np), "d params"),
          compare(to_double(dx), slice(fd, np, vars.size() - np), "dx")};
}

TEST(NnLinear, GradientsMatchFiniteDifferences) {
  const LinearCase cases[] = {
      {13, 11, 7, 1, true, false}, {13, 11, 7, 1, true, true}, {3, 17, 9, 4, true, true},
      {29, 5, 3, 1, false, false}, {9, 1, 67, 1, true, true},  {1, 6, 5, 2, true, false},
  };
  unsigned seed = 100;
  for (const auto& c : cases) {
    SCOPED_TRACE("in " + std::to_string(c.in) + " out " + std::to_string(c.out) + " points " +
                 std::to_string(c.points) + " slabs " + std::to_string(c.slabs) + (c.bias ? " bias" : "") +
                 (c.weight_norm ? " wn" : ""));
    const auto [dp, dx] = check_linear(c, seed += 10);
    EXPECT_GRAD_OK(dp);
    EXPECT_GRAD_OK(dx);
  }
}

// ---- Activations ----------------------------------------------------------------------------
std::vector<float> activation_inputs(nn::ActivationKind k, size_t n, unsigned seed) {
  // Softplus(100) curves within |z| ≲ 0.05; ReLU has a kink at 0 that differences must not straddle.
  if (k == nn::ActivationKind::Softplus) return away_from_zero(n, seed, 1e-3f, 0.06f);
  if (k == nn::ActivationKind::ReLU) return away_from_zero(n, seed, 0.05f, 1.5f);
  return away_from_zero(n, seed, 0.05f, 2.0f);
}

Check check_activation(nn::ActivationKind k, float beta, size_t P, size_t F, size_t S, unsigned seed) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  nn::Activation act(ctx, k, F, beta);
  auto zv = activation_inputs(k, P * F, seed);
  const auto tv = test::random_floats(P * F * (S - 1), seed + 1);
  zv.insert(zv.end(), tv.begin(), tv.end());
  nn::Tensor z(ctx, zv, P, F, S, "z");
  const auto r = test::random_floats(P * F * S, seed + 2);
  nn::Tensor dy(ctx, r, P, F, S, "dy");
  poison(act.forward(ctx, z));
  poison(act.backward(ctx, dy));
  const auto y = act.forward(ctx, z).download(q);
  const auto dz = act.backward(ctx, dy).download(q);
  std::vector<double> vars = to_double(zv);
  auto h = [&]() {
    HT t(P, F, S);
    t.v = vars;
    return activation(k, beta, t);
  };
  const HT yref = h();
  for (size_t i = 0; i < y.size(); ++i) EXPECT_NEAR(y[i], yref.v[i], 2e-6 * (1 + std::fabs(yref.v[i]))) << i;
  const auto rd = to_double(r);
  const auto fd = finite_differences(
      vars, 0, vars.size(), [&] { return dot(h(), rd); }, k == nn::ActivationKind::Softplus ? 1e-6 : 1e-5);
  return compare(to_double(dz), fd, "dz");
}

TEST(NnActivation, EveryKindWithTangentsMatchesFiniteDifferences) {
  using K = nn::ActivationKind;
  unsigned seed = 300;
  for (auto [k, beta] : {std::pair{K::Identity, 1.0f},
                         {K::ReLU, 1.0f},
                         {K::Softplus, 100.0f},
                         {K::Softplus, 1.0f},
                         {K::Sigmoid, 1.0f},
                         {K::Tanh, 1.0f}}) {
    for (size_t S : {size_t(1), size_t(4)}) {
      SCOPED_TRACE(nn::activation_name(k) + " beta " + std::to_string(beta) + " slabs " + std::to_string(S));
      EXPECT_GRAD_OK(check_activation(k, beta, 9, 7, S, seed += 7));
    }
  }
}

TEST(NnActivation, SoftplusIsStableForLargeBetaTimesX) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const std::vector<float> z = {-50.0f, -5.0f, -0.3f, 0.3f, 5.0f, 50.0f, 1e4f};
  nn::Activation act(ctx, nn::ActivationKind::Softplus, z.size(), 100.0f);
  std::vector<float> zz = z;
  zz.insert(zz.end(), z.size(), 1.0f);  // slab 1: unit tangents, so it carries f'(z)
  nn::Tensor zt(ctx, zz, 1, z.size(), 2, "z");
  const auto y = act.forward(ctx, zt).download(q);
  for (size_t i = 0; i < z.size(); ++i) {
    double f = 0, d = 0;
    act_eval(nn::ActivationKind::Softplus, z[i], 100.0, f, d);
    EXPECT_TRUE(std::isfinite(y[i])) << z[i];
    EXPECT_NEAR(y[i], f, 1e-6 * (1 + std::fabs(f))) << z[i];
    EXPECT_NEAR(y[z.size() + i], d, 1e-6) << "derivative at " << z[i];
  }
  EXPECT_EQ(y[6], 1e4f);
  EXPECT_GE(y[0], 0.0f);
}

// A NaN pre-activation stays NaN through Softplus and σ (a min/max that drops NaN would make it a
// finite 0 and hide it from the loss), in the activation and in a network's fused GEMM epilogues;
// ±∞ give Softplus ∞ / 0 and σ 1 / 0. Lanes beside a NaN are untouched.
TEST(NnActivation, SoftplusAndSigmaKeepNaNAndInfinities) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  std::vector<float> z(37, 0.25f);  // past one 16-lane group, with a tail
  z[3] = nan, z[17] = nan, z[36] = nan, z[5] = inf, z[6] = -inf;
  std::vector<float> zz = z;
  zz.insert(zz.end(), z.size(), 1.0f);  // unit tangents: slab 1 carries σ(βz)
  nn::Activation act(ctx, nn::ActivationKind::Softplus, z.size(), 100.0f);
  const auto y = act.forward(ctx, nn::Tensor(ctx, zz, 1, z.size(), 2, "z")).download(q);
  const size_t n = z.size();
  for (size_t i : {size_t(3), size_t(17), size_t(36)}) {
    EXPECT_TRUE(std::isnan(y[i])) << "Softplus(NaN) at " << i << " is " << y[i];
    EXPECT_TRUE(std::isnan(y[n + i])) << "σ(NaN) at " << i << " is " << y[n + i];
  }
  EXPECT_EQ(y[5], inf);
  EXPECT_EQ(y[n + 5], 1.0f);
  EXPECT_EQ(y[6], 0.0f);
  EXPECT_EQ(y[n + 6], 0.0f);
  for (size_t i : {size_t(0), size_t(4), size_t(16), size_t(18), size_t(35)}) {
    EXPECT_TRUE(std::isfinite(y[i]) && y[i] > 0) << i;
    EXPECT_TRUE(std::isfinite(y[n + i])) << i;
  }

  // Through a network: the reference occupancy MLP (Softplus(100) in its GEMM epilogues).
  const auto cfg =
      nn::MlpConfig::load(std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / "nn" / "configs" / "occupancy.json");
  nn::ParameterStore store;
  nn::Mlp mlp(ctx, store, cfg);
  store.allocate(ctx);
  mlp.initialize(ctx, 7);
  nn::Tensor x(ctx, {0.01f, 0.02f, -0.01f, nan, 0.1f, 0.2f, 0.3f, 0.2f, 0.1f}, 3, 3, 1, "x");
  const auto out = mlp.forward(ctx, x).download(q);
  EXPECT_TRUE(std::isfinite(out[0])) << out[0];
  EXPECT_TRUE(std::isnan(out[1])) << "a NaN input came out as " << out[1];
  EXPECT_TRUE(std::isfinite(out[2])) << out[2];
}

// kernels/nn_softplus.cl replaces the builtin exp and log1p by polynomials: Softplus and σ must
// keep float accuracy relative to their own value over the whole range, tiny values included
// (log1p(e)/e interpolated, not log(1 + e)), and flush only below the stated 1e-30.
TEST(NnActivation, SoftplusPolynomialsKeepRelativeAccuracyOverTheWholeRange) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  for (const float beta : {1.0f, 100.0f}) {
    std::vector<float> z;
    for (int i = 0; i <= 30001; ++i)
      z.push_back((-75.0f + 150.0f * float(i) / 30001.0f) / beta);  // odd count: tail
    for (const float t : {1e-7f, -1e-7f, 1e-20f, -1e-20f, 0.0f}) z.push_back(t);
    const size_t n = z.size();
    std::vector<float> zz = z;
    zz.insert(zz.end(), n, 1.0f);  // unit tangents: slab 1 carries σ(βz)
    nn::Activation act(ctx, nn::ActivationKind::Softplus, n, beta);
    const auto y = act.forward(ctx, nn::Tensor(ctx, zz, 1, n, 2, "z")).download(q);
    double worst_f = 0, worst_d = 0;
    for (size_t i = 0; i < n; ++i) {
      // The reference at the float product βz the kernel forms (its rounding, up to 4e-6
      // relative in exp(−|βz|) at |βz| = 70, is the input's, not the polynomials').
      const double bz = double(beta * z[i]);
      const double f = (std::max(bz, 0.0) + std::log1p(std::exp(-std::fabs(bz)))) / beta;
      const double d = bz >= 0 ? 1.0 / (1.0 + std::exp(-bz)) : std::exp(bz) / (1.0 + std::exp(bz));
      if (bz < -69.0) {  // flushed: absolute error below e^-69/β
        EXPECT_LE(std::fabs(y[i] - f), 1.1e-30) << bz;
        EXPECT_LE(std::fabs(y[n + i] - d), 1.1e-30) << bz;
        continue;
      }
      worst_f = std::max(worst_f, std::fabs(y[i] - f) / f);
      worst_d = std::max(worst_d, std::fabs(y[n + i] - d) / d);
    }
    EXPECT_LT(worst_f, 1.5e-6) << "beta " << beta;  // measured 1.7–1.9e-7 (1.4 ulp)
    EXPECT_LT(worst_d, 1.5e-6) << "beta " << beta;
    std::cout << "Softplus(" << beta << "): worst relative error f " << worst_f << ", sigma " << worst_d
              << "\n";
  }
}

// ---- Frequency encoding ----------------------------------------------------------------------
TEST(NnFrequencyEncoding, ValuesLayoutAndGradientsWithTangents) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  // P past one 16-point group of the kernel, with a tail (37 = 2·16 + 5).
  for (auto [P, d, L, S] :
       {std::tuple{size_t(5), size_t(3), size_t(4), size_t(4)}, {7, 6, 10, 1}, {3, 2, 1, 3}, {37, 3, 3, 2}}) {
    SCOPED_TRACE("P " + std::to_string(P) + " d " + std::to_string(d) + " L " + std::to_string(L));
    nn::FrequencyEncoding enc(ctx, d, L);
    EXPECT_EQ(enc.output_features(), d * (1 + 2 * L));
    const auto xv = test::random_floats(P * d * S, unsigned(400 + L), -1.0f, 1.0f);
    nn::Tensor x(ctx, xv, P, d, S, "x");
    const auto r = test::random_floats(P * enc.output_features() * S, 401);
    nn::Tensor dy(ctx, r, P, enc.output_features(), S, "dy");
    poison(enc.forward(ctx, x));
    poison(enc.backward(ctx, dy));
    const auto y = enc.forward(ctx, x).download(q);
    const auto dx = enc.backward(ctx, dy).download(q);
    // Layout, written out: feature 0..d-1 = x, then sin(x), cos(x), sin(2x), cos(2x), …
    const size_t F = enc.output_features();
    EXPECT_FLOAT_EQ(y[0], xv[0]);
    EXPECT_NEAR(y[d], std::sin(xv[0]), 1e-6);
    EXPECT_NEAR(y[2 * d], std::cos(xv[0]), 1e-6);
    if (L > 1) {
      EXPECT_NEAR(y[3 * d + 1], std::sin(2.0 * xv[1]), 1e-6);
    }
    std::vector<double> vars = to_double(xv);
    auto h = [&] {
      HT t(P, d, S);
      t.v = vars;
      return frequency(t, L);
    };
    const HT yref = h();
    for (size_t i = 0; i < y.size(); ++i)
      ASSERT_NEAR(y[i], yref.v[i], 2e-5 * (1 + std::fabs(yref.v[i]))) << i;
    EXPECT_EQ(y.size(), P * F * S);
    const auto rd = to_double(r);
    EXPECT_GRAD_OK(
        compare(to_double(dx), finite_differences(vars, 0, vars.size(), [&] { return dot(h(), rd); }), "dx"));
  }
}

// ---- Concatenation, skip, Hadamard -----------------------------------------------------------
TEST(NnConcat, SkipConnectionGradientsAndAccumulation) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const size_t P = 7, fa = 5, fb = 3, S = 2;
  nn::Concat cat(ctx, fa, fb, nn::Concat::skip_scale());
  const auto av = test::random_floats(P * fa * S, 500), bv = test::random_floats(P * fb * S, 501);
  nn::Tensor a(ctx, av, P, fa, S, "a"), b(ctx, bv, P, fb, S, "b");
  const auto r = test::random_floats(P * (fa + fb) * S, 502);
  nn::Tensor dy(ctx, r, P, fa + fb, S, "dy");
  poison(cat.forward(ctx, a, b));
  cat.backward(ctx, dy);
  poison(cat.d_a());
  poison(cat.d_b());
  const auto y = cat.forward(ctx, a, b).download(q);
  cat.backward(ctx, dy);
  std::vector<double> vars = to_double(av);
  for (float v : bv) vars.push_back(v);
  auto h = [&] {
    HT ta(P, fa, S), tb(P, fb, S);
    std::copy(vars.begin(), vars.begin() + long(av.size()), ta.v.begin());
    std::copy(vars.begin() + long(av.size()), vars.end(), tb.v.begin());
    return concat(ta, tb, 1.0 / std::sqrt(2.0));
  };
  const HT yref = h();
  for (size_t i = 0; i < y.size(); ++i) ASSERT_NEAR(y[i], yref.v[i], 1e-6) << i;
  const auto rd = to_double(r);
  const auto fd = finite_differences(vars, 0, vars.size(), [&] { return dot(h(), rd); });
  EXPECT_GRAD_OK(compare(to_double(cat.d_a().download(q)), slice(fd, 0, av.size()), "da"));
  EXPECT_GRAD_OK(compare(to_double(cat.d_b().download(q)), slice(fd, av.size(), bv.size()), "db"));
  // backward_accumulate_b adds onto what is there.
  const auto base = test::random_floats(P * fb * S, 503);
  nn::Tensor acc(ctx, base, P, fb, S, "acc");
  cat.backward_accumulate_b(ctx, dy, acc);
  const auto got = acc.download(q);
  std::vector<double> added(got.size());
  for (size_t i = 0; i < got.size(); ++i) added[i] = double(got[i]) - double(base[i]);
  EXPECT_GRAD_OK(compare(added, slice(fd, av.size(), bv.size()), "accumulated db"));
}

TEST(NnHadamard, ProductGradientsWithTangents) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const size_t P = 7, F = 5, S = 3;
  nn::Hadamard had(ctx);
  const auto av = test::random_floats(P * F * S, 510), bv = test::random_floats(P * F * S, 511);
  nn::Tensor a(ctx, av, P, F, S, "a"), b(ctx, bv, P, F, S, "b");
  const auto r = test::random_floats(P * F * S, 512);
  nn::Tensor dy(ctx, r, P, F, S, "dy");
  poison(had.forward(ctx, a, b));
  had.backward(ctx, dy);
  poison(had.d_a());
  poison(had.d_b());
  const auto y = had.forward(ctx, a, b).download(q);
  had.backward(ctx, dy);
  std::vector<double> vars = to_double(av);
  for (float v : bv) vars.push_back(v);
  auto h = [&] {
    HT ta(P, F, S), tb(P, F, S);
    std::copy(vars.begin(), vars.begin() + long(av.size()), ta.v.begin());
    std::copy(vars.begin() + long(av.size()), vars.end(), tb.v.begin());
    return hadamard(ta, tb);
  };
  const HT yref = h();
  for (size_t i = 0; i < y.size(); ++i) ASSERT_NEAR(y[i], yref.v[i], 1e-6) << i;
  const auto rd = to_double(r);
  const auto fd = finite_differences(vars, 0, vars.size(), [&] { return dot(h(), rd); });
  EXPECT_GRAD_OK(compare(to_double(had.d_a().download(q)), slice(fd, 0, av.size()), "da"));
  EXPECT_GRAD_OK(compare(to_double(had.d_b().download(q)), slice(fd, av.size(), av.size()), "db"));
}

TEST(NnNormalize, RowNormalisationGradients) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  for (auto [P, F] : {std::pair{size_t(7), size_t(3)}, {size_t(5), size_t(5)}}) {
    nn::L2Normalize norm(ctx, F);
    const auto xv = test::random_floats(P * F, unsigned(520 + F));
    nn::Tensor x(ctx, xv, P, F, 1, "x");
    const auto r = test::random_floats(P * F, 521);
    nn::Tensor dy(ctx, r, P, F, 1, "dy");
    poison(norm.forward(ctx, x));
    poison(norm.backward(ctx, dy));
    const auto y = norm.forward(ctx, x).download(q);
    const auto dx = norm.backward(ctx, dy).download(q);
    std::vector<double> vars = to_double(xv);
    auto h = [&] {
      HT t(P, F);
      t.v = vars;
      return normalize_rows(t);
    };
    const HT yref = h();
    for (size_t i = 0; i < y.size(); ++i) ASSERT_NEAR(y[i], yref.v[i], 1e-6) << i;
    const auto rd = to_double(r);
    EXPECT_GRAD_OK(
        compare(to_double(dx), finite_differences(vars, 0, vars.size(), [&] { return dot(h(), rd); }), "dx"));
  }
}

TEST(NnJacobian, SplitJoinAndPerPointRowsRoundTrip) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const size_t P = 5, F = 2, S = 4;
  const auto v = test::random_floats(P * F * S, 530);
  nn::Tensor t(ctx, v, P, F, S, "t"), value, jac, rows, back, joined;
  nn::split_tangents(ctx, t, value, jac);
  EXPECT_EQ(value.download(q), std::vector<float>(v.begin(), v.begin() + long(P * F)));
  EXPECT_EQ(jac.points(), (S - 1) * P);
  nn::slabs_to_rows(ctx, jac, P, rows);
  ASSERT_EQ(rows.features(), (S - 1) * F);
  const auto rv = rows.download(q);
  for (size_t p = 0; p < P; ++p)
    for (size_t k = 0; k < S - 1; ++k)
      for (size_t f = 0; f < F; ++f)
        ASSERT_EQ(rv[(p * (S - 1) + k) * F + f], v[((1 + k) * P + p) * F + f]) << p << "," << k << "," << f;
  nn::rows_to_slabs(ctx, rows, S - 1, back);
  EXPECT_EQ(back.download(q), jac.download(q));
  nn::join_tangents(ctx, &value, back, P, joined);
  EXPECT_EQ(joined.download(q), v);
  nn::join_tangents(ctx, nullptr, back, P, joined);
  const auto z = joined.download(q);
  for (size_t i = 0; i < P * F; ++i) ASSERT_EQ(z[i], 0.0f);
}

// ---- Hierarchical softmax --------------------------------------------------------------------
void check_hsoftmax(const std::vector<int>& parents, size_t P, unsigned seed, size_t S = 1) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  nn::HierarchicalSoftmax hs(ctx, nn::KinematicTree(parents), 20.0f);
  const size_t J = parents.size(), L = hs.input_features();
  const auto xv = test::random_floats(P * L * S, seed, -0.25f, 0.25f);  // ×20: ±5
  nn::Tensor x(ctx, xv, P, L, S, "logits");
  const auto r = test::random_floats(P * J * S, seed + 1);
  nn::Tensor dw(ctx, r, P, J, S, "dw");
  poison(hs.forward(ctx, x));
  poison(hs.backward(ctx, dw));
  const auto w = hs.forward(ctx, x).download(q);
  const auto dx = hs.backward(ctx, dw).download(q);
  std::vector<double> vars = to_double(xv);
  auto h = [&] {
    HT t(P, L, S);
    t.v = vars;
    return hierarchical_softmax(t, parents, 20.0);
  };
  const HT wref = h();
  for (size_t p = 0; p < P; ++p) {
    double sum = 0;
    for (size_t j = 0; j < J; ++j) {
      ASSERT_NEAR(w[p * J + j], wref.at(0, p, j), 1e-6) << "point " << p << " joint " << j;
      EXPECT_GE(w[p * J + j], 0.0f);
      sum += w[p * J + j];
    }
    EXPECT_NEAR(sum, 1.0, 1e-5) << "weights of point " << p;
  }
  // Tangent slabs against the host's dual-number walk (itself checked against differences below).
  for (size_t i = P * J; i < w.size(); ++i)
    ASSERT_NEAR(w[i], wref.v[i], 1e-4 * (1 + std::fabs(wref.v[i]))) << i;
  const auto rd = to_double(r);
  EXPECT_GRAD_OK(
      compare(to_double(dx), finite_differences(vars, 0, vars.size(), [&] { return dot(h(), rd); }), "dx"));
}

TEST(NnHierarchicalSoftmax, SmplxTreeHas59LogitsAndTheReferenceGates) {
  const auto t = nn::KinematicTree::smplx();
  EXPECT_EQ(t.joints(), 55u);
  EXPECT_EQ(t.logits(), 59u);
  EXPECT_EQ(t.gate[0], 0);    // the root's own logit
  EXPECT_EQ(t.gate[9], 55);   // spine3
  EXPECT_EQ(t.gate[15], 56);  // head
  EXPECT_EQ(t.gate[20], 57);  // left wrist
  EXPECT_EQ(t.gate[21], 58);  // right wrist
  EXPECT_EQ(t.gate[12], 15);  // neck → head: the single child's own logit
  EXPECT_EQ(t.gate[22], -1);  // jaw is a leaf
  // Every logit used exactly once.
  std::vector<int> uses(t.logits(), 0);
  for (size_t j = 0; j < t.joints(); ++j) {
    if (t.gate[j] >= 0) ++uses[t.gate[j]];
    const int c0 = t.child_start[j], c1 = t.child_start[j + 1];
    if (c1 - c0 > 1)
      for (int c = c0; c < c1; ++c) ++uses[t.children[c]];
  }
  for (size_t l = 0; l < t.logits(); ++l) EXPECT_EQ(uses[l], 1) << "logit " << l;
}

TEST(NnHierarchicalSoftmax, SmplxGradientsMatchFiniteDifferences) {
  check_hsoftmax(nn::KinematicTree::smplx().parents, 5, 600);
}

TEST(NnHierarchicalSoftmax, MadeUpRigsGradientsMatchFiniteDifferences) {
  // A root with two children, a three-way branch below it, a two-way branch, chains and leaves,
  // joints not in breadth-first order.
  check_hsoftmax({-1, 0, 0, 1, 1, 1, 2, 6, 6, 3, 9, 4}, 9, 610);
  // A root with a single child (its own logit is then unused) and a parent listed after its child.
  check_hsoftmax({-1, 0, 4, 1, 1, 2}, 3, 620);
  EXPECT_THROW(nn::KinematicTree({-1, 0, -1}), ArgumentError);  // two roots
  EXPECT_THROW(nn::KinematicTree({1, 0}), ArgumentError);       // no root
}

// Shape faults are ArgumentError (a std::invalid_argument), not ocl::Error (reserved for failed
// OpenCL calls): existing catch sites of std::invalid_argument see them.
TEST(NnErrors, ShapeFaultsAreArgumentErrorsNotOpenClErrors) {
  auto& ctx = test::context();
  nn::Concat concat(ctx, 3, 3);
  nn::Tensor a(ctx, 5, 3, 1, "a"), bad(ctx, 6, 3, 1, "bad");
  try {
    (void)concat.forward(ctx, a, bad);
    ADD_FAILURE() << "concat of 5 and 6 points did not throw";
  } catch (const ocl::Error& e) {
    ADD_FAILURE() << "a shape fault threw ocl::Error: " << e.what();
  } catch (const ArgumentError& e) {
    EXPECT_NE(std::string(e.what()).find("concat"), std::string::npos) << e.what();
  }
  EXPECT_THROW(nn::KinematicTree({}), std::invalid_argument);
  nn::ParameterStore store;
  EXPECT_THROW(nn::Linear(ctx, store, "zero", 0, 3), std::invalid_argument);
}

// An MLP config nested 10⁵ deep is refused before nlohmann::json parses (and would recurse on) it.
TEST(NnErrors, DeeplyNestedMlpConfigIsRefusedByName) {
  const auto path = test::temp_dir("nn-config") / "deep.json";
  std::ofstream(path) << R"({"hidden": )" << std::string(100000, '[') << std::string(100000, ']') << "}";
  try {
    (void)nn::MlpConfig::load(path);
    ADD_FAILURE() << "a config nested 10^5 deep loaded";
  } catch (const ArgumentError& e) {
    EXPECT_NE(std::string(e.what()).find("deep.json: line 1: JSON nests deeper than 512 levels"),
              std::string::npos)
        << e.what();
  }
}

TEST(NnHierarchicalSoftmax, ReverseModeThroughTangentsMatchesFiniteDifferences) {
  // A loss on the weights and on their tangents: gradients to the logits and to their tangents.
  check_hsoftmax(nn::KinematicTree::smplx().parents, 3, 640, 3);
  check_hsoftmax({-1, 0, 0, 1, 1, 1, 2, 6, 6, 3, 9, 4}, 5, 650, 4);
  check_hsoftmax({-1, 0, 4, 1, 1, 2}, 3, 660, 2);
}

// The generated straight-line forward against the generic tree walk of kernels/nn_softmax.cl (its
// template), on the same random logits and tangents: they differ only by the rounding of their
// exp (FMA-only against the builtin), over full 8-point chunks and a tail.
TEST(NnHierarchicalSoftmax, GeneratedForwardMatchesTheGenericWalk) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  for (const auto& parents :
       {nn::KinematicTree::smplx().parents, std::vector<int>{-1, 0, 0, 1, 1, 1, 2, 6, 6, 3, 9, 4}}) {
    const nn::KinematicTree tree(parents);
    nn::HierarchicalSoftmax hs(ctx, tree, 20.0f);
    const size_t P = 21, J = tree.joints(), L = tree.logits(), S = 3;
    const auto xv = test::random_floats(P * L * S, 670, -0.25f, 0.25f);
    nn::Tensor x(ctx, xv, P, L, S, "logits with tangents");
    poison(hs.forward(ctx, x));
    const auto generated = hs.forward(ctx, x).download(q);

    ocl::Kernel generic(nn::program(ctx, "nn_softmax.cl", "-DNN_MAX_JOINTS=64"), "nn_hsoftmax_forward");
    std::vector<int> kids = tree.children;
    if (kids.empty()) kids.push_back(0);
    ocl::Buffer<int> order(ctx, tree.order, "order"), starts(ctx, tree.child_start, "starts"),
        children(ctx, kids, "children"), gate(ctx, tree.gate, "gate");
    nn::Tensor w(ctx, P, J, S, "generic weights");
    poison(w);
    generic.set_args(x.buffer(), w.buffer(), cl_uint(P), cl_uint(J), cl_uint(L), cl_uint(S), 20.0f, order,
                     starts, children, gate);
    generic.launch1d(q, P, 64);
    const auto reference = w.download(q);
    ASSERT_EQ(generated.size(), reference.size());
    for (size_t i = 0; i < generated.size(); ++i)
      ASSERT_NEAR(generated[i], reference[i], 2e-6f * (1.0f + std::fabs(reference[i]))) << "entry " << i;
    // A generator that dropped the tangents, or a tail that wrote past its rows, would not match.
    EXPECT_NE(reference[P * J], 0.0f);
  }
}

TEST(NnHierarchicalSoftmax, TangentsMatchFiniteDifferencesOfTheWeights) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  for (const auto& parents :
       {nn::KinematicTree::smplx().parents, std::vector<int>{-1, 0, 0, 1, 1, 1, 2, 6, 6, 3}}) {
    nn::HierarchicalSoftmax hs(ctx, nn::KinematicTree(parents), 20.0f);
    const size_t P = 3, J = parents.size(), L = hs.input_features(), S = 3;
    const auto xv = test::random_floats(P * L * S, 630, -0.25f, 0.25f);
    nn::Tensor x(ctx, xv, P, L, S, "logits with tangents");
    poison(hs.forward(ctx, x));
    const auto w = hs.forward(ctx, x).download(q);
    std::vector<double> got, want;
    for (size_t k = 1; k < S; ++k) {
      HT up(P, L), dn(P, L);
      const double h = 1e-6;
      for (size_t i = 0; i < P * L; ++i) {
        up.v[i] = double(xv[i]) + h * xv[k * P * L + i];
        dn.v[i] = double(xv[i]) - h * xv[k * P * L + i];
      }
      const HT wu = hierarchical_softmax(up, parents, 20.0), wd = hierarchical_softmax(dn, parents, 20.0);
      for (size_t i = 0; i < P * J; ++i) {
        want.push_back((wu.v[i] - wd.v[i]) / (2 * h));
        got.push_back(w[k * P * J + i]);
      }
    }
    EXPECT_GRAD_OK(compare(got, want, "∂w along the tangent"));
  }
}

// ---- Losses ----------------------------------------------------------------------------------
TEST(NnLoss, EveryKindWithMasksAndWeights) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const size_t P = 67, F = 3;
  const auto zv = test::random_floats(P * F, 700, -3.0f, 3.0f);
  auto yv = test::random_floats(P * F, 701, 0.0f, 1.0f);
  const auto wv = test::random_floats(P, 702, 0.2f, 2.0f);
  std::vector<std::uint8_t> mv(P);
  for (size_t p = 0; p < P; ++p) mv[p] = (p * 7) % 3 != 0;
  nn::Tensor z(ctx, zv, P, F, 1, "z"), y(ctx, yv, P, F, 1, "y");
  ocl::Buffer<float> wb(ctx, wv, "weights");
  ocl::Buffer<std::uint8_t> mb(ctx, mv, "mask");
  size_t kept = 0;
  for (auto m : mv) kept += m;
  using K = nn::LossKind;
  for (K kind : {K::BCEWithLogits, K::MSE, K::L1}) {
    for (int variant = 0; variant < 5; ++variant) {
      const bool use_w = variant == 1 || variant == 3, use_m = variant >= 2;
      const auto red = variant == 4 ? nn::Reduction::MaskedMean
                                    : (variant == 3 ? nn::Reduction::Sum : nn::Reduction::Mean);
      SCOPED_TRACE("loss " + std::to_string(int(kind)) + " variant " + std::to_string(variant));
      nn::Loss loss(ctx, kind, red, 1.5f);
      const nn::LossInputs in{&z, &y, use_w ? &wb : nullptr, use_m ? &mb : nullptr};
      const float value = loss.forward(ctx, in);
      ocl::Buffer<float> on_device(ctx, 1, "loss value");
      on_device.poison(q);
      loss.forward_into(ctx, in, on_device);
      EXPECT_EQ(on_device.download(q)[0], value);
      poison(loss.backward(ctx));
      const auto dz = loss.backward(ctx).download(q);
      const double scale = 1.5 * (red == nn::Reduction::Sum    ? 1.0
                                  : red == nn::Reduction::Mean ? 1.0 / double(P * F)
                                                               : 1.0 / double(kept * F));
      std::vector<double> vars = to_double(zv), wd = use_w ? to_double(wv) : std::vector<double>{};
      std::vector<int> md;
      if (use_m) md.assign(mv.begin(), mv.end());
      const HT yt = from_floats(yv, P, F);
      auto h = [&] {
        HT t(P, F);
        t.v = vars;
        return nnref::loss(kind, t, yt, wd, md, scale);
      };
      EXPECT_NEAR(value, h(), 1e-5 * std::fabs(h()) + 1e-7);
      EXPECT_GRAD_OK(compare(to_double(dz), finite_differences(vars, 0, vars.size(), h), "dz"));
    }
  }
}

// ---- Mutation tests: the checks above can fail ------------------------------------------------
TEST(NnMutation, LinearWeightGradientThatDropsThePointInTheTailIsCaught) {
  const LinearCase c{13, 11, 7, 1, true, true};
  {
    MutationGuard m(nn::Mutation::LinearWeightGradDropsLastPoint);
    const auto [dp, dx] = check_linear(c, 900);
    EXPECT_GT(dp.failed, 0u) << "the gradient check did not notice a wrong weight gradient";
    EXPECT_EQ(dx.failed, 0u);  // the input gradient is not mutated
  }
  const auto [dp, dx] = check_linear(c, 900);
  EXPECT_EQ(dp.failed, 0u) << dp.first;
}

TEST(NnMutation, SoftplusWithoutBetaInTheSecondDerivativeIsCaught) {
  {
    MutationGuard m(nn::Mutation::SoftplusSecondDerivative);
    EXPECT_GT(check_activation(nn::ActivationKind::Softplus, 100.0f, 9, 7, 4, 910).failed, 0u);
    // Without tangents the second derivative is not used: the mutated kernel still passes.
    EXPECT_EQ(check_activation(nn::ActivationKind::Softplus, 100.0f, 9, 7, 1, 910).failed, 0u);
  }
  EXPECT_EQ(check_activation(nn::ActivationKind::Softplus, 100.0f, 9, 7, 4, 910).failed, 0u);
}

}  // namespace
