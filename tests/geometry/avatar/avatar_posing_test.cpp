// Posing by IDN⁻¹ (geometry/avatar/avatar_posing.hpp) against float64 host references built from
// the parameters read back from the store (tests/nn/reference.hpp): the fixed point against a
// float64 Newton solve of x_c + s·f_delta(x_c) = x_o on a random IDN (random parameters, points and
// condition; chunk tails; work buffers poisoned), the round trip measured on the host, the
// reference's one-step error, weights and LBS at x_c against host weights and host LBS; a
// non-contracting IDN (large delta scale) that reaches the Newton fallback, which is counted; a
// budget of one iteration that leaves vertices counted as not converged; the ablation without the
// IDN (x_c = x_o bit for bit); a deliberately wrong step (-DCTRLAVATAR_MUTATE_STEP=1) that the host
// check catches; bad arguments.
#include <gtest/gtest.h>

#include <array>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <functional>

#include "geometry/avatar/avatar_posing.hpp"
#include "tests/geometry/avatar/small_avatar.hpp"
#include "tests/nn/reference.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;
using nnref::HT;

namespace {

constexpr size_t kP = 37;  // odd: kernel tails, and chunks of 16 leave a tail of 5

// The model's networks in float64 on the parameters the device uses.
struct Host {
  AvatarConfig cfg;
  std::vector<double> theta;
  test::ParameterRange skin, cond, delta;
  std::vector<float> condition;
  // The delta's reach at x_o (AvatarModel::delta_mask), or none: 1 everywhere.
  std::function<double(const float* x_o)> mask_of;

  // D(x) = x + s·f_delta(x) for P points; slabs 1..3 of the result: ∂D/∂x_k when tangents.
  // With `mask` (one value per point), D_m(x) = x + m·(D(x) − x).
  HT idn(const std::vector<double>& xc, bool tangents, const std::vector<double>& mask = {}) const {
    const size_t P = xc.size() / 3, S = tangents ? 4 : 1;
    HT x(P, 3, S);
    for (size_t p = 0; p < P; ++p)
      for (size_t k = 0; k < 3; ++k) {
        x.at(0, p, k) = xc[3 * p + k];
        for (size_t s = 1; s < S; ++s) x.at(s, p, k) = (s - 1 == k) ? 1.0 : 0.0;
      }
    if (!cfg.idn) return x;
    HT c(P, kConditionWidth, S);
    for (size_t p = 0; p < P; ++p)
      for (size_t k = 0; k < kConditionWidth; ++k) c.at(0, p, k) = condition[k];
    const HT fc = nnref::mlp(cfg.f_cond, test::slice(theta, cond), c);
    const HT u = nnref::concat(nnref::hadamard(nnref::frequency(x, cfg.fusion_frequencies), fc), fc, 1.0);
    const HT d = nnref::mlp(cfg.f_delta, test::slice(theta, delta), u);
    HT y = x;
    for (size_t i = 0; i < y.v.size(); ++i) y.v[i] += double(cfg.delta_scale) * d.v[i];
    // The delta's reach per point: D_m = x + m·(D − x), on the value and the tangent slabs alike.
    if (!mask.empty())
      for (size_t sl = 0; sl < S; ++sl)
        for (size_t p = 0; p < P; ++p)
          for (size_t k = 0; k < 3; ++k)
            y.at(sl, p, k) = x.at(sl, p, k) + mask[p] * (y.at(sl, p, k) - x.at(sl, p, k));
    return y;
  }
  std::vector<double> masks(const std::vector<float>& xo) const {
    std::vector<double> m;
    if (mask_of)
      for (size_t p = 0; p < xo.size() / 3; ++p) m.push_back(mask_of(&xo[3 * p]));
    return m;
  }
  // ‖D(x_c) − x_o‖ per point.
  std::vector<double> round_trip(const std::vector<double>& xc, const std::vector<float>& xo) const {
    const HT y = idn(xc, false, masks(xo));
    std::vector<double> e(xc.size() / 3);
    for (size_t p = 0; p < e.size(); ++p) {
      double s = 0;
      for (size_t k = 0; k < 3; ++k) s += std::pow(y.at(0, p, k) - double(xo[3 * p + k]), 2);
      e[p] = std::sqrt(s);
    }
    return e;
  }
  // The float64 solve: Newton with the exact Jacobian (Cramer's rule) and backtracking, from x_o, to 1e-12.
  std::vector<double> solve(const std::vector<float>& xo) const {
    using V3 = std::array<double, 3>;
    const size_t P = xo.size() / 3;
    std::vector<double> out(3 * P);
    auto norm = [](const V3& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); };
    for (size_t p = 0; p < P; ++p) {
      const V3 target{xo[3 * p], xo[3 * p + 1], xo[3 * p + 2]};
      V3 x = target;
      double J[3][3];  // J[r][c] = ∂D_r/∂x_c
      auto eval = [&](const V3& at, bool jac) {
        const HT y = idn({at[0], at[1], at[2]}, jac, masks({xo[3 * p], xo[3 * p + 1], xo[3 * p + 2]}));
        if (jac)
          for (size_t r = 0; r < 3; ++r)
            for (size_t c = 0; c < 3; ++c) J[r][c] = y.at(c + 1, 0, r);
        return V3{y.at(0, 0, 0) - target[0], y.at(0, 0, 1) - target[1], y.at(0, 0, 2) - target[2]};
      };
      auto det3 = [](const double m[3][3]) {
        return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
               m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
               m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
      };
      V3 r = eval(x, true);
      for (int it = 0; it < 60 && norm(r) > 1e-12; ++it) {
        const double det = det3(J);
        V3 step{};
        for (size_t c = 0; c < 3; ++c) {
          double m[3][3];
          for (size_t i = 0; i < 3; ++i)
            for (size_t j = 0; j < 3; ++j) m[i][j] = j == c ? r[i] : J[i][j];
          step[c] = det3(m) / det;
        }
        double lambda = 1;
        V3 xn{x[0] - step[0], x[1] - step[1], x[2] - step[2]};
        V3 rn = eval(xn, false);
        while (norm(rn) >= norm(r) && lambda > 1e-4) {
          lambda *= 0.5;
          for (size_t k = 0; k < 3; ++k) xn[k] = x[k] - lambda * step[k];
          rn = eval(xn, false);
        }
        x = xn;
        r = eval(x, true);
      }
      for (size_t k = 0; k < 3; ++k) out[3 * p + k] = x[k];
    }
    return out;
  }
  // Skinning weights (P × J) at x_c.
  HT weights(const std::vector<double>& xc) const {
    HT x(xc.size() / 3, 3, 1);
    x.v = xc;
    return nnref::hierarchical_softmax(nnref::mlp(cfg.skinning, test::slice(theta, skin), x),
                                       test::kChainParents, 20.0);
  }
};

// A small avatar with parameters moved off their initial values (geometric init zeroes many
// weights) by ±noise, its host mirror, random canonical vertices and a random condition.
struct Scene {
  std::unique_ptr<AvatarModel> model;
  Host host;
  std::vector<float> xo, bones;
};

Scene make_scene(bool idn, float delta_scale, float noise = 0.15f) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  AvatarConfig cfg = test::small_avatar_config();
  cfg.idn = idn;
  cfg.delta_scale = delta_scale;
  Scene s;
  s.model = std::make_unique<AvatarModel>(ctx, cfg, nn::KinematicTree(test::kChainParents));
  s.model->initialize(ctx, 42);
  std::vector<float> theta = s.model->store().download_params(q);
  const auto jitter = test::random_floats(theta.size(), 3, -noise, noise);
  for (size_t i = 0; i < theta.size(); ++i) theta[i] += jitter[i];
  s.model->store().upload_params(q, theta);
  s.host.cfg = s.model->config();
  s.host.theta = test::to_double(s.model->store().download_params(q));  // read back from the store
  s.host.skin = test::range_of(s.model->skinning().mlp());
  if (idn) {
    s.host.cond = test::range_of(*s.model->f_cond());
    s.host.delta = test::range_of(*s.model->f_delta());
  }
  const auto pose = test::random_floats(kBodyPoseWidth, 5, -1.2f, 1.2f);
  const auto expr = test::random_floats(kExpressionWidth, 6, -1.0f, 1.0f);
  s.host.condition = pose_condition(pose, expr);
  s.xo = test::random_floats(3 * kP, 11, -0.9f, 0.9f);
  s.bones = test::chain_bones(0.5, Eigen::Vector3d(0.2, 0.3, 1.0));
  return s;
}

PosedAvatar run(Scene& s, PosingOptions o) {
  AvatarPoser poser(test::context(), o);
  return poser.pose(test::context(), *s.model, s.xo, s.host.condition, s.bones);
}

size_t count(const PosedAvatar& r, PosingStatus st) {
  return size_t(std::count(r.status.begin(), r.status.end(), st));
}

// Posed vertices against host LBS of the device's x_c with host weights at that x_c; the weights too.
void expect_lbs(const Scene& s, const PosedAvatar& r) {
  const std::vector<double> xc = test::to_double(r.canonical);
  const HT w = s.host.weights(xc);
  const size_t J = test::kChainJoints;
  ASSERT_EQ(r.weights.size(), kP * J);
  double worst_w = 0, worst_x = 0;
  for (size_t p = 0; p < kP; ++p) {
    double A[12] = {0};
    for (size_t j = 0; j < J; ++j) {
      worst_w = std::max(worst_w, std::fabs(double(r.weights[p * J + j]) - w.at(0, p, j)));
      for (int k = 0; k < 12; ++k) A[k] += w.at(0, p, j) * double(s.bones[12 * j + size_t(k)]);
    }
    for (int row = 0; row < 3; ++row) {
      const double y = A[4 * row] * xc[3 * p] + A[4 * row + 1] * xc[3 * p + 1] +
                       A[4 * row + 2] * xc[3 * p + 2] + A[4 * row + 3];
      worst_x = std::max(worst_x, std::fabs(double(r.posed[3 * p + size_t(row)]) - y));
    }
  }
  EXPECT_LT(worst_w, 2e-5) << "skinning weights at x_c";
  EXPECT_LT(worst_x, 2e-5) << "posed vertices against host LBS";
}

// FNV-1a of the bits (printed: the same on 1 and 2 PoCL threads).
unsigned long long bits_hash(const std::vector<float>& v) {
  unsigned long long h = 1469598103934665603ull;
  for (float f : v) {
    std::uint32_t u;
    std::memcpy(&u, &f, 4);
    h = (h ^ u) * 1099511628211ull;
  }
  return h;
}

TEST(AvatarPosing, DeltaForwardAndJacobianMatchFloat64) {
  Scene s = make_scene(true, 0.1f, 0.8f);
  auto& ctx = test::context();
  nn::Tensor x(ctx, s.xo, kP, 3, 1, "x_c");
  for (bool jac : {false, true}) {
    nnref::poison(s.model->delta_forward(ctx, x, s.host.condition, jac));
    const auto got = s.model->delta_forward(ctx, x, s.host.condition, jac).download(ctx.queue());
    const HT want = s.host.idn(test::to_double(s.xo), jac);
    ASSERT_EQ(got.size(), want.v.size());
    double worst = 0;
    for (size_t i = 0; i < got.size(); ++i)
      worst = std::max(worst, std::fabs(got[i] - want.v[i]) / (1e-2 + std::fabs(want.v[i])));
    EXPECT_LT(worst, 1e-4) << (jac ? "with the Jacobian columns" : "value");
  }
  // The layers' state is the delta's now: an occupancy backward must refuse.
  nn::Tensor d(ctx, std::vector<float>(kP, 1.0f), kP, 1, 1, "d_occ");
  EXPECT_THROW(s.model->occupancy_backward(ctx, d), std::logic_error);
}

TEST(AvatarPosing, FixedPointMatchesFloat64Solve) {
  Scene s = make_scene(true, 0.1f, 0.8f);  // a bent IDN: the one step is off by millimetres
  PosingOptions o;
  o.max_chunk_points = 16;
  o.poison = true;
  o.with_weights = true;
  const PosedAvatar r = run(s, o);
  const auto& rep = r.report;
  EXPECT_EQ(rep.chunks, 3u);
  EXPECT_EQ(rep.not_converged, 0u);
  EXPECT_GE(rep.iterations, 2);
  const std::vector<double> want = s.host.solve(s.xo);
  const std::vector<double> host_err = s.host.round_trip(test::to_double(r.canonical), s.xo);
  double worst_x = 0, worst_e = 0, worst_report = 0;
  for (size_t p = 0; p < kP; ++p) {
    ASSERT_NE(r.status[p], PosingStatus::NotConverged) << "vertex " << p;
    for (int k = 0; k < 3; ++k)
      worst_x =
          std::max(worst_x, std::fabs(double(r.canonical[3 * p + size_t(k)]) - want[3 * p + size_t(k)]));
    worst_e = std::max(worst_e, host_err[p]);
    worst_report = std::max(worst_report, std::fabs(host_err[p] - double(r.error[p])));
  }
  EXPECT_LT(worst_x, 3e-5) << "x_c against the float64 solve";
  EXPECT_LT(worst_e, o.tolerance_m + 2e-6) << "round trip of x_c measured in float64";
  EXPECT_LT(worst_report, 2e-6) << "the reported round trip against float64";
  EXPECT_LE(rep.max_error_m, double(o.tolerance_m));

  // The reference's one step x_o − s·f_delta(x_o), evaluated on the host: its round trip is what was
  // reported.
  const HT d0 = s.host.idn(test::to_double(s.xo), false);
  std::vector<double> one_step(3 * kP);
  for (size_t i = 0; i < one_step.size(); ++i) one_step[i] = 2.0 * double(s.xo[i]) - d0.v[i];
  const std::vector<double> ref_err = s.host.round_trip(one_step, s.xo);
  double worst_ref = 0, max_ref = 0;
  for (size_t p = 0; p < kP; ++p) {
    worst_ref = std::max(worst_ref, std::fabs(ref_err[p] - double(r.reference_error[p])));
    max_ref = std::max(max_ref, ref_err[p]);
  }
  EXPECT_LT(worst_ref, 1e-5 + 1e-3 * max_ref) << "the one-step reference error";
  EXPECT_NEAR(rep.max_reference_error_m, max_ref, 1e-5 + 1e-3 * max_ref);
  EXPECT_GT(rep.max_reference_error_m, 10.0 * rep.max_error_m) << "the one step should be materially worse";
  expect_lbs(s, r);

  // Deterministic: the same bits again (no poison, which must not matter).
  o.poison = false;
  const PosedAvatar again = run(s, o);
  EXPECT_EQ(again.canonical, r.canonical);
  EXPECT_EQ(again.posed, r.posed);
  std::printf(
      "fixed point: %d iterations, %zu point evaluations, max error %.3g m (one step %.3g m), newton %zu, "
      "bits %016llx\n",
      rep.iterations, rep.fixed_point_point_evaluations, rep.max_error_m, rep.max_reference_error_m,
      rep.newton_vertices, bits_hash(r.posed));
}

TEST(AvatarPosing, NonContractingReachesNewtonAndIsCounted) {
  Scene s = make_scene(true, 6.0f);  // s·‖∂f/∂x‖ above 1 at about half the vertices
  PosingOptions o;
  o.poison = true;
  o.with_weights = true;
  const PosedAvatar r = run(s, o);
  const auto& rep = r.report;
  const size_t newton_ok = count(r, PosingStatus::Newton), failed = count(r, PosingStatus::NotConverged);
  std::printf(
      "large delta: newton %zu (converged %zu), not converged %zu, %d fixed-point / %d newton iterations\n",
      rep.newton_vertices, newton_ok, rep.not_converged, rep.iterations, rep.newton_iterations);
  EXPECT_GT(newton_ok, 0u) << "the plain iteration should not contract everywhere at this scale";
  EXPECT_GE(rep.newton_vertices, newton_ok);
  EXPECT_EQ(rep.not_converged, failed);
  // Vertices that stopped iterating were not evaluated again (the pass compacts the active ones).
  EXPECT_LT(rep.fixed_point_point_evaluations, size_t(rep.iterations + 1) * kP);
  EXPECT_GT(rep.newton_point_evaluations, 0u);
  // Every status tells the truth, measured in float64.
  const std::vector<double> host_err = s.host.round_trip(test::to_double(r.canonical), s.xo);
  for (size_t p = 0; p < kP; ++p) {
    EXPECT_NEAR(host_err[p], double(r.error[p]), 1e-5 + 1e-4 * host_err[p]) << "vertex " << p;
    if (r.status[p] == PosingStatus::NotConverged)
      EXPECT_GE(host_err[p], o.tolerance_m - 1e-5) << "vertex " << p;
    else
      EXPECT_LT(host_err[p], o.tolerance_m + 1e-5) << "vertex " << p;
  }
  expect_lbs(s, r);

  // Without the fallback the same vertices are counted as not converged.
  o.max_newton_iterations = 0;
  const PosedAvatar plain = run(s, o);
  EXPECT_EQ(plain.report.newton_vertices, rep.newton_vertices);
  EXPECT_EQ(count(plain, PosingStatus::FixedPoint), count(r, PosingStatus::FixedPoint));
  EXPECT_EQ(plain.report.not_converged, kP - count(plain, PosingStatus::FixedPoint));
  EXPECT_GE(plain.report.not_converged, rep.newton_vertices);
  EXPECT_EQ(count(plain, PosingStatus::Newton), 0u);
}

TEST(AvatarPosing, IterationBudgetCountsNotConverged) {
  Scene s = make_scene(true, 0.1f);
  PosingOptions o;
  o.max_iterations = 1;  // the reference's one step and nothing more
  o.max_newton_iterations = 0;
  o.poison = true;
  const PosedAvatar r = run(s, o);
  const std::vector<double> host_err = s.host.round_trip(test::to_double(r.canonical), s.xo);
  size_t above = 0;
  for (size_t p = 0; p < kP; ++p) above += host_err[p] >= o.tolerance_m ? 1 : 0;
  EXPECT_GT(above, kP / 2);
  EXPECT_EQ(r.report.not_converged, above);
  EXPECT_EQ(count(r, PosingStatus::NotConverged), above);
  EXPECT_EQ(r.report.iterations, 1);
}

TEST(AvatarPosing, WithoutIdnCanonicalIsTheInputBitForBit) {
  Scene s = make_scene(false, 0.1f);
  PosingOptions o;
  o.poison = true;
  o.with_weights = true;
  const PosedAvatar r = run(s, o);
  EXPECT_EQ(r.canonical, s.xo);
  EXPECT_EQ(r.report.not_converged, 0u);
  EXPECT_EQ(r.report.iterations, 0);
  EXPECT_EQ(r.report.max_error_m, 0.0);
  expect_lbs(s, r);
}

TEST(AvatarPosing, MutatedStepIsCaught) {
  Scene s = make_scene(true, 0.1f);
  PosingOptions o;
  o.mutate_step = true;
  const PosedAvatar r = run(s, o);
  // The mutated solve believes itself converged ...
  EXPECT_LE(r.report.max_error_m, double(o.tolerance_m));
  // ... and the float64 round trip shows it is not (the check the first test makes).
  const std::vector<double> host_err = s.host.round_trip(test::to_double(r.canonical), s.xo);
  EXPECT_GT(*std::max_element(host_err.begin(), host_err.end()), 100.0 * o.tolerance_m);
}

// The chunk follows the device memory the code believes (CTRLAVATAR_MAX_ALLOC_MB), not a fixed count;
// a chunked pose equals the unchunked one within float rounding.
TEST(AvatarPosing, ChunksFollowTheDeviceMemory) {
  Scene s = make_scene(true, 0.1f, 0.8f);
  auto& ctx = test::context();
  AvatarPoser poser(ctx);
  const size_t unlimited = poser.chunk_points(ctx, *s.model);
  struct Limit {  // unset again however the test leaves
    Limit() { setenv("CTRLAVATAR_MAX_ALLOC_MB", "1", 1); }
    ~Limit() { unsetenv("CTRLAVATAR_MAX_ALLOC_MB"); }
  };
  auto limit = std::make_unique<Limit>();
  const size_t small = poser.chunk_points(ctx, *s.model);
  ASSERT_LT(small, unlimited);
  ASSERT_GT(small, 0u);
  // 3 chunks and a tail, against the same vertices in one chunk.
  const size_t V = 3 * small + 5;
  s.xo = test::random_floats(3 * V, 12, -0.9f, 0.9f);
  const PosedAvatar chunked = poser.pose(ctx, *s.model, s.xo, s.host.condition, s.bones);
  limit.reset();
  const PosedAvatar whole = poser.pose(ctx, *s.model, s.xo, s.host.condition, s.bones);
  EXPECT_EQ(chunked.report.chunks, 4u);
  EXPECT_EQ(whole.report.chunks, 1u);
  EXPECT_EQ(chunked.report.not_converged, 0u);
  double worst = 0;
  for (size_t i = 0; i < 3 * V; ++i)
    worst = std::max(worst, double(std::fabs(chunked.posed[i] - whole.posed[i])));
  EXPECT_LT(worst, 2e-5);
  std::printf("chunk under 1 MiB: %zu points (unlimited %zu)\n", small, unlimited);
}

// The optional weight cache: vertices whose IDN offset ‖x_c − x_o‖ is below the tolerance take the
// weights at x_o (computed once per mesh), the others the weights at x_c; posed = LBS(x_c, those
// weights), both against float64. Off (0) is the exact path; a second pose reuses the cache.
TEST(AvatarPosing, WeightCacheReusesTheWeightsAtXoBelowItsTolerance) {
  Scene s = make_scene(true, 0.1f, 0.8f);
  PosingOptions o;
  o.max_chunk_points = 16;
  o.with_weights = true;
  const PosedAvatar exact = run(s, o);
  EXPECT_EQ(exact.report.weight_cache_hits, 0u);
  std::vector<float> offset(kP);
  for (size_t p = 0; p < kP; ++p) {
    double d2 = 0;
    for (int k = 0; k < 3; ++k) {
      const double d = double(exact.canonical[3 * p + size_t(k)]) - double(s.xo[3 * p + size_t(k)]);
      d2 += d * d;
    }
    offset[p] = float(std::sqrt(d2));
  }
  std::vector<float> sorted = offset;
  std::sort(sorted.begin(), sorted.end());
  ASSERT_GT(sorted.front(), 0.0f);
  o.weight_cache_m = sorted[kP / 2];  // about half the vertices below it
  o.poison = true;
  AvatarPoser poser(test::context(), o);
  const PosedAvatar first = poser.pose(test::context(), *s.model, s.xo, s.host.condition, s.bones);
  const PosedAvatar second = poser.pose(test::context(), *s.model, s.xo, s.host.condition, s.bones);
  size_t near = 0;
  for (size_t p = 0; p < kP; ++p) near += offset[p] < o.weight_cache_m ? 1 : 0;
  EXPECT_EQ(first.report.weight_cache_hits, near);
  EXPECT_GT(near, kP / 4);
  EXPECT_LT(near, kP);
  EXPECT_GT(first.report.weight_cache_fill_seconds, 0.0);
  EXPECT_EQ(second.report.weight_cache_fill_seconds, 0.0) << "the second pose refilled the cache";
  EXPECT_EQ(second.posed, first.posed);
  EXPECT_EQ(first.canonical, exact.canonical) << "the cache must not touch IDN⁻¹";

  const HT w_o = s.host.weights(test::to_double(s.xo));
  const std::vector<double> xc = test::to_double(first.canonical);
  const HT w_c = s.host.weights(xc);
  const size_t J = test::kChainJoints;
  double worst_w = 0, worst_x = 0, moved = 0;
  for (size_t p = 0; p < kP; ++p) {
    const HT& w = offset[p] < o.weight_cache_m ? w_o : w_c;
    double A[12] = {0};
    for (size_t j = 0; j < J; ++j) {
      worst_w = std::max(worst_w, std::fabs(double(first.weights[p * J + j]) - w.at(0, p, j)));
      for (int k = 0; k < 12; ++k) A[k] += w.at(0, p, j) * double(s.bones[12 * j + size_t(k)]);
    }
    for (int row = 0; row < 3; ++row) {
      const size_t i = 3 * p + size_t(row);
      const double y = A[4 * row] * xc[3 * p] + A[4 * row + 1] * xc[3 * p + 1] +
                       A[4 * row + 2] * xc[3 * p + 2] + A[4 * row + 3];
      worst_x = std::max(worst_x, std::fabs(double(first.posed[i]) - y));
      moved = std::max(moved, double(std::fabs(first.posed[i] - exact.posed[i])));
    }
  }
  EXPECT_LT(worst_w, 2e-5) << "cached weights at x_o, the others at x_c";
  EXPECT_LT(worst_x, 2e-5) << "posed vertices against host LBS with those weights";
  EXPECT_GT(moved, 1e-7) << "the cached weights changed nothing: is the cache used?";
  std::printf("weight cache at %.3g m: %zu of %zu vertices cached, posed vertices move by up to %.3g m\n",
              double(o.weight_cache_m), near, kP, moved);
}

// The delta's reach (AvatarModel::delta_mask): m = 0 leaves x_c = x_o bit for bit, a partial m
// solves x_c + m·s·f_delta(x_c) = x_o against the float64 solve, on the fixed point (a bent IDN)
// and through the Newton fallback (a non-contracting one, where the masks are gathered).
TEST(AvatarPosing, DeltaMaskScalesTheDeltaPerVertex) {
  auto mask = [](const float* x) { return float(std::clamp(0.5 + 0.8 * double(x[0]), 0.0, 1.0)); };
  for (float scale : {0.1f, 6.0f}) {
    Scene s = make_scene(true, scale, scale < 1 ? 0.8f : 0.15f);
    s.model->set_delta_mask(mask);
    s.host.mask_of = [&](const float* x) { return double(mask(x)); };
    PosingOptions o;
    o.max_chunk_points = 16;
    o.poison = true;
    o.with_weights = true;
    const PosedAvatar r = run(s, o);
    const std::vector<double> host_err = s.host.round_trip(test::to_double(r.canonical), s.xo);
    const std::vector<double> want = s.host.solve(s.xo);
    size_t zero = 0, partial = 0, compared = 0;
    double worst_x = 0;
    for (size_t p = 0; p < kP; ++p) {
      const float m = mask(&s.xo[3 * p]);
      if (m == 0.0f) {
        ++zero;
        for (int k = 0; k < 3; ++k) EXPECT_EQ(r.canonical[3 * p + size_t(k)], s.xo[3 * p + size_t(k)]) << p;
      }
      partial += m > 0.0f && m < 1.0f;
      EXPECT_NEAR(host_err[p], double(r.error[p]), 1e-5 + 1e-4 * host_err[p])
          << "scale " << scale << " vertex " << p;
      if (r.status[p] == PosingStatus::NotConverged) {
        EXPECT_GE(host_err[p], o.tolerance_m - 1e-5) << "vertex " << p;
        continue;
      }
      EXPECT_LT(host_err[p], o.tolerance_m + 2e-6) << "scale " << scale << " vertex " << p;
      if (scale < 1) {
        ++compared;
        for (int k = 0; k < 3; ++k)
          worst_x =
              std::max(worst_x, std::fabs(double(r.canonical[3 * p + size_t(k)]) - want[3 * p + size_t(k)]));
      }
    }
    EXPECT_GT(zero, 3u);
    EXPECT_GT(partial, 10u);
    if (scale < 1) {
      EXPECT_EQ(compared, kP);
      EXPECT_LT(worst_x, 3e-5) << "x_c against the float64 solve of the masked IDN";
    } else {
      EXPECT_GT(count(r, PosingStatus::Newton), 0u) << "the fallback should run with the mask too";
    }
    expect_lbs(s, r);
  }
  // A mask outside [0, 1] is refused, naming the vertex.
  Scene s = make_scene(true, 0.1f);
  s.model->set_delta_mask([](const float*) { return 1.5f; });
  try {
    run(s, PosingOptions{});
    ADD_FAILURE() << "a mask of 1.5 was accepted";
  } catch (const ArgumentError& e) {
    EXPECT_NE(std::string(e.what()).find("delta mask at vertex 0"), std::string::npos) << e.what();
  }
}

TEST(AvatarPosing, BadArgumentsAreNamed) {
  Scene s = make_scene(true, 0.1f);
  auto& ctx = test::context();
  AvatarPoser poser(ctx);
  auto message = [&](const std::vector<float>& xo, const std::vector<float>& cond,
                     const std::vector<float>& bones) {
    try {
      poser.pose(ctx, *s.model, xo, cond, bones);
    } catch (const ArgumentError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message(s.xo, s.host.condition, {1, 2, 3}).find("bones"), std::string::npos);
  EXPECT_NE(message(s.xo, {1, 2}, s.bones).find("condition"), std::string::npos);
  EXPECT_NE(message({1, 2}, s.host.condition, s.bones).find("canonical_vertices"), std::string::npos);
  std::vector<float> nan_xo = s.xo;
  nan_xo[7] = std::nanf("");
  EXPECT_NE(message(nan_xo, s.host.condition, s.bones).find("vertex 2"), std::string::npos);
  PosingOptions bad;
  bad.max_iterations = 0;
  EXPECT_THROW(AvatarPoser(ctx, bad), ArgumentError);
}

// eval's idn_off: with the IDN trained, bypass_delta poses x_c = x_o bit for bit (no solve), and
// the same avatar without the bypass moves the points (so the option is not a no-op).
TEST(AvatarPosing, BypassedDeltaKeepsTheInputBitForBit) {
  Scene s = make_scene(true, 0.1f);
  PosingOptions o;
  o.poison = true;
  o.with_weights = true;
  o.bypass_delta = true;
  const PosedAvatar r = run(s, o);
  EXPECT_EQ(r.canonical, s.xo);
  EXPECT_EQ(r.report.iterations, 0);
  EXPECT_EQ(r.report.idn_evaluations, 0);
  EXPECT_EQ(r.report.max_error_m, 0.0);
  expect_lbs(s, r);
  o.bypass_delta = false;
  EXPECT_NE(run(s, o).canonical, s.xo);
}

}  // namespace
