// The avatar model (geometry/avatar/avatar_model.hpp) against a float64 host composition of the
// nn references (tests/nn/reference.hpp): the occupancy logit and its gradient ∂occ/∂x_c through
// the IDN, and the gradient of a loss on both (the shape of the BCE + normal losses) to every
// parameter of occupancy, f_delta and f_cond and to x_c — central differences of the float64 host
// function along random directions, outputs poisoned, a mutated delta backward that must fail.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "geometry/avatar/avatar_model.hpp"
#include "tests/nn/reference.hpp"
#include "tests/geometry/avatar/small_avatar.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;
using nnref::HT;

namespace {

const std::vector<int>& kParents = test::kChainParents;

// The reference configs, narrowed: every structural feature kept (encodings, skips, weight norm,
// geometric init), widths and depths small so the float64 reference and the checks are quick.
AvatarConfig small_config(bool idn, bool mutate = false) {
  const nn::KinematicTree tree(kParents);
  AvatarConfig c =
      AvatarConfig::load(std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / "nn" / "configs", tree, idn);
  c.skinning.hidden = 8;
  c.skinning.layers = 2;
  c.occupancy.hidden = 32;  // above the encoded 27 (the skip)
  c.occupancy.layers = 4;
  c.occupancy.skip = {2};
  c.f_cond.hidden = 8;
  c.f_delta.hidden = 58;  // above the fused 54 (the skip)
  c.f_delta.layers = 3;
  c.f_delta.skip = {2};
  c.mutate_backward = mutate;
  return c;
}

struct HostModel {
  AvatarConfig config;
  test::ParameterRange occ, cond, delta;
  // occupancy logits (and with_gradient: ∂occ/∂x_c in slabs 1..3) in float64.
  HT occupancy(const std::vector<double>& theta, const std::vector<double>& xc,
               const std::vector<float>& condition, bool with_gradient) const {
    const size_t P = xc.size() / 3, S = with_gradient ? 4 : 1;
    HT x(P, 3, S);
    for (size_t p = 0; p < P; ++p)
      for (size_t k = 0; k < 3; ++k) {
        x.at(0, p, k) = xc[3 * p + k];
        for (size_t s = 1; s < S; ++s) x.at(s, p, k) = (s - 1 == k) ? 1.0 : 0.0;
      }
    if (!config.idn) return nnref::mlp(config.occupancy, test::slice(theta, occ), x);
    HT c(P, kConditionWidth, S);
    for (size_t p = 0; p < P; ++p)
      for (size_t k = 0; k < kConditionWidth; ++k) c.at(0, p, k) = condition[k];
    const HT fc = nnref::mlp(config.f_cond, test::slice(theta, cond), c);
    const HT u = nnref::concat(nnref::hadamard(nnref::frequency(x, config.fusion_frequencies), fc), fc, 1.0);
    const HT d = nnref::mlp(config.f_delta, test::slice(theta, delta), u);
    HT xo = x;
    for (size_t i = 0; i < xo.v.size(); ++i) xo.v[i] += double(config.delta_scale) * d.v[i];
    return nnref::mlp(config.occupancy, test::slice(theta, occ), xo);
  }
};

std::vector<float> random_condition(unsigned seed) {
  std::vector<float> pose = test::random_floats(kBodyPoseWidth, seed, -1.2f, 1.2f);
  std::vector<float> expr = test::random_floats(kExpressionWidth, seed + 1, -1.0f, 1.0f);
  return pose_condition(pose, expr);
}

// Builds a small model, moves its parameters off the initial values (geometric init zeroes many
// weights, which would hide wrong gradients), runs forward + backward of
// L = Σ_{s,p} r_{s,p}·out_{s,p} and compares with the host. Returns the largest relative error
// over the directional checks of each network and of x_c.
struct Outcome {
  double forward_error = 0, occupancy_grad = 0, f_delta_grad = 0, f_cond_grad = 0, x_grad = 0;
};

Outcome run_check(bool idn, bool mutate, bool with_gradient) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  AvatarModel model(ctx, small_config(idn, mutate), nn::KinematicTree(kParents));
  model.initialize(ctx, 42);
  std::vector<float> theta_f = model.store().download_params(q);
  const auto noise = test::random_floats(theta_f.size(), 3, -0.15f, 0.15f);
  for (size_t i = 0; i < theta_f.size(); ++i) theta_f[i] += noise[i];
  model.store().upload_params(q, theta_f);
  const std::vector<double> theta = test::to_double(theta_f);

  HostModel host{model.config(), test::range_of(model.occupancy()), {}, {}};
  if (idn) {
    host.cond = test::range_of(*model.f_cond());
    host.delta = test::range_of(*model.f_delta());
  }
  const size_t P = 37;  // odd: tails of every kernel
  const auto xc_f = test::random_floats(3 * P, 11, -0.9f, 0.9f);
  const auto cond = random_condition(5);
  const size_t S = with_gradient ? 4 : 1;
  const auto r_f = test::random_floats(P * S, 17, -1.0f, 1.0f);
  const std::vector<double> r = test::to_double(r_f);

  Outcome out;
  nn::Tensor xc(ctx, xc_f, P, 3, 1, "x_c");
  // Twice, with everything the first run wrote poisoned before the second: every element is written.
  std::vector<float> got, grads, dx;
  for (int run = 0; run < 2; ++run) {
    if (run == 1) {
      nnref::poison(model.occupancy_forward(ctx, xc, cond, with_gradient));
      nnref::poison(model.x_o());
    }
    model.store().zero_grad(q);
    const nn::Tensor& occ = model.occupancy_forward(ctx, xc, cond, with_gradient);
    got = occ.download(q);
    nn::Tensor d_occ(ctx, r_f, P, 1, S, "dL/docc");
    const nn::Tensor& g = model.occupancy_backward(ctx, d_occ);
    dx = g.download(q);
    grads = model.store().download_grads(q);
    if (run == 0) nnref::poison(g);
  }
  const HT want = host.occupancy(theta, test::to_double(xc_f), cond, with_gradient);
  for (size_t i = 0; i < want.v.size(); ++i)
    out.forward_error =
        std::max(out.forward_error, std::fabs(got[i] - want.v[i]) / (1e-3 + std::fabs(want.v[i])));
  if (!(got.size() == want.v.size())) out.forward_error = 1e9;
  for (float v : got)
    if (!std::isfinite(v)) out.forward_error = 1e9;

  auto loss = [&](const std::vector<double>& th, const std::vector<double>& x) {
    return nnref::dot(host.occupancy(th, x, cond, with_gradient), r);
  };
  std::mt19937 rng(23);
  std::uniform_real_distribution<double> u(-1, 1);
  // Directional derivative over one network's parameters, three random directions.
  auto check = [&](test::ParameterRange range) {
    double worst = 0;
    for (int dir = 0; dir < 3; ++dir) {
      std::vector<double> v(theta.size(), 0.0);
      double analytic = 0;
      for (size_t k = range.offset; k < range.offset + range.count; ++k) {
        v[k] = u(rng);
        analytic += v[k] * grads[k];
      }
      const double h = 1e-5;
      std::vector<double> tp(theta), tm(theta);
      for (size_t k = 0; k < theta.size(); ++k) tp[k] += h * v[k], tm[k] -= h * v[k];
      const double numeric = (loss(tp, test::to_double(xc_f)) - loss(tm, test::to_double(xc_f))) / (2 * h);
      worst = std::max(worst, std::fabs(analytic - numeric) / (1e-3 + std::fabs(numeric)));
    }
    return worst;
  };
  out.occupancy_grad = check(host.occ);
  if (idn) {
    out.f_delta_grad = check(host.delta);
    out.f_cond_grad = check(host.cond);
  }
  // dL/dx_c, coordinate by coordinate (slab 0 of the returned gradient).
  std::vector<double> x = test::to_double(xc_f);
  const auto fd = test::finite_differences(
      x, 0, x.size(), [&] { return loss(theta, x); }, 1e-6, test::Step::Absolute);
  double num = 0, den = 0;
  for (size_t i = 0; i < fd.size(); ++i) {
    num += (dx[i] - fd[i]) * (dx[i] - fd[i]);
    den += fd[i] * fd[i];
  }
  out.x_grad = std::sqrt(num / std::max(den, 1e-30));
  std::cout << (idn ? "IDN" : "no IDN") << (with_gradient ? ", with ∂occ/∂x_c" : "")
            << (mutate ? ", MUTATED" : "") << ": forward " << out.forward_error << ", occupancy "
            << out.occupancy_grad << ", f_delta " << out.f_delta_grad << ", f_cond " << out.f_cond_grad
            << ", x_c " << out.x_grad << "\n";
  return out;
}

constexpr double kTol = 2e-3;

TEST(AvatarModel, OccupancyThroughTheIdnMatchesTheHost) {
  const Outcome o = run_check(true, false, false);
  EXPECT_LT(o.forward_error, 1e-4);
  EXPECT_LT(o.occupancy_grad, kTol);
  EXPECT_LT(o.f_delta_grad, kTol);
  EXPECT_LT(o.f_cond_grad, kTol);
  EXPECT_LT(o.x_grad, kTol);
}

// The normal loss's input: ∂occ/∂x_c through the delta, and a loss on it reaching every network
// (second derivatives of the Softplus layers included).
TEST(AvatarModel, OccupancyGradientThroughTheIdnMatchesTheHost) {
  const Outcome o = run_check(true, false, true);
  EXPECT_LT(o.forward_error, 1e-4);
  EXPECT_LT(o.occupancy_grad, kTol);
  EXPECT_LT(o.f_delta_grad, kTol);
  EXPECT_LT(o.f_cond_grad, kTol);
  EXPECT_LT(o.x_grad, kTol);
}

TEST(AvatarModel, WithoutTheIdnOccupancySeesTheCanonicalPoint) {
  const Outcome o = run_check(false, false, true);
  EXPECT_LT(o.forward_error, 1e-4);
  EXPECT_LT(o.occupancy_grad, kTol);
  EXPECT_LT(o.x_grad, kTol);
  auto& ctx = test::context();
  AvatarModel model(ctx, small_config(false), nn::KinematicTree(kParents));
  EXPECT_EQ(model.f_cond(), nullptr);
  EXPECT_EQ(model.f_delta(), nullptr);
  for (const auto& v : model.store().views()) EXPECT_TRUE(v.name.rfind("f_", 0) != 0) << v.name;
}

TEST(AvatarModel, AMutatedDeltaBackwardFailsTheCheck) {
  const Outcome o = run_check(true, true, true);
  EXPECT_LT(o.occupancy_grad, kTol);  // untouched by the mutation
  EXPECT_GT(o.f_delta_grad, 10 * kTol);
  EXPECT_GT(o.f_cond_grad, 10 * kTol);
  EXPECT_GT(o.x_grad, kTol);  // the delta is a tenth of x_o: measured 6e-3 mutated, 3e-6 not
}

// Geometric init at the reference size: the initial occupancy is a blob around the origin (inside
// at the centre, outside beyond the unit sphere), whatever the pose condition.
TEST(AvatarModel, GeometricInitStartsInsideAtTheCentre) {
  auto& ctx = test::context();
  const nn::KinematicTree tree = nn::KinematicTree::smplx();
  AvatarModel model(
      ctx, AvatarConfig::load(std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / "nn" / "configs", tree), tree);
  model.initialize(ctx, 42);
  const std::vector<float> pts{0, 0, 0, 0.05f, -0.02f, 0.03f, 1.7f, 0, 0, 0, -1.7f, 0, 0, 0, 1.7f};
  nn::Tensor x(ctx, pts, 5, 3, 1, "x_c");
  const auto occ = model.occupancy_forward(ctx, x, random_condition(9), false).download(ctx.queue());
  EXPECT_GT(occ[0], 0.0f);
  EXPECT_GT(occ[1], 0.0f);
  for (int i = 2; i < 5; ++i) EXPECT_LT(occ[size_t(i)], 0.0f) << "point " << i;
}

TEST(AvatarModel, BadConfigsAndConditionsAreNamed) {
  const nn::KinematicTree tree(kParents);
  AvatarConfig c = small_config(true);
  c.f_delta.input = 50;
  for (int twice = 0; twice < 2; ++twice) try {
      c.validate(tree);
      ADD_FAILURE() << "no error";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("f_delta"), std::string::npos) << e.what();
      c = small_config(true);
      c.f_delta.hidden = 40;  // not above its input 54, with a skip
    }
  EXPECT_THROW(pose_condition(std::vector<float>(62), std::vector<float>(10)), std::invalid_argument);
}

}  // namespace
