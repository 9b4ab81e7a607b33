// The fused narrow-MLP forward (nn/fused_mlp.hpp, kernels/nn_mlp_fused.cl) against a float64
// host evaluation of the same network (weight normalisation applied on the host from v and g)
// and against the layer-by-layer forward, on the skinning and f_cond reference configs, a point
// count with a tail of the 16-point work-items, a poisoned output, and after the parameters
// change (the fused forward reads the current weights). Networks it cannot run are refused
// with the reason.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "nn/fused_mlp.hpp"
#include "nn/mlp.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;

namespace {

nn::MlpConfig config(const std::string& name) {
  return nn::MlpConfig::load(std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / "nn" / "configs" /
                             (name + ".json"));
}

// y = mlp(x) in float64 from the store's current values.
std::vector<double> host_forward(ocl::Queue& q, const nn::ParameterStore& store, const nn::MlpConfig& c,
                                 const std::vector<float>& x, size_t P) {
  const auto shapes = c.layer_shapes();
  std::vector<double> out(P * c.output);
  std::vector<std::vector<double>> W(shapes.size()), b(shapes.size());
  for (size_t l = 0; l < shapes.size(); ++l) {
    const auto [in, o] = shapes[l];
    const std::string p = "l" + std::to_string(l) + ".";
    const auto bias = store.values(q, p + "bias");
    b[l].assign(bias.begin(), bias.end());
    W[l].resize(in * o);
    if (c.weight_norm) {
      const auto v = store.values(q, p + "v"), g = store.values(q, p + "g");
      for (size_t r = 0; r < o; ++r) {
        double n2 = 0;
        for (size_t i = 0; i < in; ++i) n2 += double(v[r * in + i]) * v[r * in + i];
        for (size_t i = 0; i < in; ++i) W[l][r * in + i] = g[r] * v[r * in + i] / std::sqrt(n2);
      }
    } else {
      const auto w = store.values(q, p + "weight");
      W[l].assign(w.begin(), w.end());
    }
  }
  for (size_t pt = 0; pt < P; ++pt) {
    std::vector<double> h(x.begin() + long(pt * c.input), x.begin() + long((pt + 1) * c.input));
    for (size_t l = 0; l < shapes.size(); ++l) {
      const auto [in, o] = shapes[l];
      std::vector<double> z(o);
      for (size_t r = 0; r < o; ++r) {
        double s = b[l][r];
        for (size_t i = 0; i < in; ++i) s += W[l][r * in + i] * h[i];
        const double bz = c.beta * s;
        z[r] =
            l + 1 < shapes.size() ? (std::max(bz, 0.0) + std::log1p(std::exp(-std::fabs(bz)))) / c.beta : s;
      }
      h = z;
    }
    for (size_t j = 0; j < c.output; ++j) out[pt * c.output + j] = h[j];
  }
  return out;
}

size_t count_far(const std::vector<float>& got, const std::vector<double>& want, double tol) {
  size_t bad = 0;
  for (size_t i = 0; i < want.size(); ++i)
    if (!(std::fabs(got[i] - want[i]) <= tol * (1 + std::fabs(want[i])))) ++bad;
  return bad;
}

}  // namespace

TEST(NnFusedMlp, SkinningAndFcondMatchFloat64AndTheLayerByLayerForward) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  for (const std::string name : {"skinning", "f_cond"}) {
    SCOPED_TRACE(name);
    const auto cfg = config(name);
    nn::ParameterStore store;
    nn::Mlp mlp(ctx, store, cfg);
    store.allocate(ctx);
    mlp.initialize(ctx, 11);
    std::string why;
    ASSERT_TRUE(nn::FusedMlpForward::supports(mlp, &why)) << why;
    nn::FusedMlpForward fused(ctx, mlp);

    const size_t P = 1037;  // 64 full work-items of 16 points and a tail of 13
    const auto x = test::random_floats(P * cfg.input, 5, -1.0f, 1.0f);
    const nn::Tensor xt(ctx, x, P, cfg.input, 1, "x");
    for (int round = 0; round < 2; ++round) {
      if (round == 1) {  // new parameters: the fused forward must follow the store
        auto p = store.download_params(q);
        const auto noise = test::random_floats(p.size(), 9, -0.02f, 0.02f);
        for (size_t i = 0; i < p.size(); ++i) p[i] += noise[i];
        store.upload_params(q, p);
      }
      const auto want = host_forward(q, store, cfg, x, P);
      const auto layered = mlp.forward(ctx, xt).download(q);
      fused.forward(ctx, xt);
      const_cast<nn::Tensor&>(fused.forward(ctx, xt)).buffer().poison(q);  // the next run must write all
      const auto got = fused.forward(ctx, xt).download(q);
      ASSERT_EQ(got.size(), P * cfg.output);
      EXPECT_EQ(count_far(got, want, 2e-5), 0u) << "fused vs float64, round " << round;
      EXPECT_EQ(count_far(layered, want, 2e-5), 0u) << "layer by layer vs float64, round " << round;
      double worst = 0;
      for (size_t i = 0; i < want.size(); ++i) worst = std::max(worst, std::fabs(got[i] - want[i]));
      std::cout << name << " round " << round << ": fused worst |error| vs float64 " << worst << "\n";
      const nn::Tensor xt1(ctx, std::vector<float>(x.begin(), x.begin() + long(cfg.input)), 1, cfg.input, 1,
                           "x1");
      const auto one = fused.forward(ctx, xt1).download(q);  // a single point: lanes 1..15 are padding
      for (size_t j = 0; j < cfg.output; ++j) EXPECT_NEAR(one[j], want[j], 2e-5 * (1 + std::fabs(want[j])));
    }
    EXPECT_THROW(fused.forward(ctx, nn::Tensor(ctx, P, cfg.input + 1, 1, "wrong width")), std::exception);
  }
}

TEST(NnFusedMlp, RefusesNetworksItCannotRunAndSaysWhy) {
  auto& ctx = test::context();
  for (const auto& [name, reason] : {std::pair<std::string, std::string>{"occupancy", "encoding"},
                                     {"f_delta", "skip"},
                                     {"colour", "encoding"}}) {
    const auto cfg = config(name);
    nn::ParameterStore store;
    nn::Mlp mlp(ctx, store, cfg);
    store.allocate(ctx);
    std::string why;
    EXPECT_FALSE(nn::FusedMlpForward::supports(mlp, &why)) << name;
    EXPECT_NE(why.find(reason), std::string::npos) << name << ": " << why;
    EXPECT_THROW(nn::FusedMlpForward(ctx, mlp), std::exception) << name;
  }
}
