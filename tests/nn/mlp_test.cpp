// Whole networks: the five reference configs build with the reference parameter counts; the
// initialisations are what REFERENCE.md says; small MLPs (widths 8–32, skip, weight norm,
// encoding) match finite differences in every parameter and input; the reference-size networks
// match along random directions; the tangent pass gives the input Jacobian, and its backward
// (second order through Softplus) matches finite differences of a loss on that Jacobian.
#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <numeric>

#include "nn/hierarchical_softmax.hpp"
#include "nn/mlp.hpp"
#include "tests/nn/reference.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::nnref;

namespace {

std::filesystem::path config_path(const std::string& name) {
  return std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / "nn" / "configs" / (name + ".json");
}

// Parameter counts straight from the REFERENCE.md table: a weight-normalised Linear has
// in·out (v) + out (g) + out (b); a plain one in·out + out. A skip at layer k makes layer k−1
// output (hidden − d_in).
size_t wn(size_t in, size_t out) { return in * out + 2 * out; }
size_t plain(size_t in, size_t out) { return in * out + out; }

TEST(NnMlpConfigs, TheFiveReferenceNetworksBuildWithTheReferenceParameterCounts) {
  struct Case {
    const char* name;
    size_t encoded, expected;
  };
  const Case cases[] = {
      {"skinning", 3, wn(3, 128) + 4 * wn(128, 128) + wn(128, 55 + 4)},
      {"occupancy", 27, wn(27, 512) + 2 * wn(512, 512) + wn(512, 512 - 27) + 4 * wn(512, 512) + wn(512, 1)},
      {"f_cond", 73, plain(73, 128) + plain(128, 128) + plain(128, 27)},
      {"f_delta", 54, wn(54, 256) + wn(256, 256) + wn(256, 256 - 54) + wn(256, 256) + wn(256, 3)},
      {"colour", 126, wn(126, 256) + wn(256, 256) + wn(256, 256 - 126) + 3 * wn(256, 256) + wn(256, 3)},
  };
  auto& ctx = test::context();
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    const auto cfg = nn::MlpConfig::load(config_path(c.name));
    EXPECT_EQ(cfg.encoded_input(), c.encoded);
    nn::ParameterStore store;
    nn::Mlp mlp(ctx, store, cfg);
    EXPECT_EQ(mlp.parameter_count(), c.expected);
    EXPECT_EQ(store.size(), c.expected);
    // The JSON round trip gives the same network.
    EXPECT_EQ(nn::MlpConfig::from_json(cfg.to_json()).to_json(), cfg.to_json());
  }
  EXPECT_EQ(nn::MlpConfig::load(config_path("colour")).output_activation, nn::ActivationKind::Sigmoid);
  EXPECT_EQ(nn::MlpConfig::load(config_path("skinning")).output, nn::KinematicTree::smplx().logits());
}

TEST(NnMlpConfigs, BadConfigsAreClearErrors) {
  const auto base = nn::MlpConfig::load(config_path("occupancy")).to_json();
  auto expect_error = [](nlohmann::json j, const std::string& needle) {
    try {
      nn::MlpConfig::from_json(j);
      ADD_FAILURE() << "accepted " << j.dump();
    } catch (const std::exception& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  auto j = base;
  j["hiden"] = 3;
  expect_error(j, "hiden");
  j = base;
  j["skip"] = {9};
  expect_error(j, "skip layer 9");
  j = base;
  j.erase("output");
  expect_error(j, "output");
  j = base;
  j["activation"] = {{"type", "swish"}};
  expect_error(j, "swish");
  j = base;
  j["hidden"] = 20;  // a skip needs hidden > 27
  expect_error(j, "skip");
  EXPECT_THROW(nn::MlpConfig::load("/nonexistent/net.json"), std::exception);
}

double mean(const std::vector<float>& v) {
  return std::accumulate(v.begin(), v.end(), 0.0) / double(v.size());
}
double stddev(const std::vector<float>& v) {
  const double m = mean(v);
  double s = 0;
  for (float x : v) s += (x - m) * (x - m);
  return std::sqrt(s / double(v.size()));
}

TEST(NnMlpInit, GeometricInitIsTheReferences) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const auto cfg = nn::MlpConfig::load(config_path("occupancy"));
  nn::ParameterStore store;
  nn::Mlp mlp(ctx, store, cfg);
  store.allocate(ctx);
  mlp.initialize(ctx, 42);
  // Last layer: N(−√π/√512, 1e−4), bias +1.
  const auto last = store.values(q, "l8.v");
  EXPECT_NEAR(mean(last), -std::sqrt(M_PI) / std::sqrt(512.0), 2e-5);
  EXPECT_NEAR(stddev(last), 1e-4, 2e-5);
  EXPECT_EQ(store.values(q, "l8.bias")[0], 1.0f);
  // First layer: only the raw-xyz columns, N(0, √2/√512); bias 0.
  const auto first = store.values(q, "l0.v");
  std::vector<float> xyz;
  for (size_t r = 0; r < 512; ++r)
    for (size_t c = 0; c < 27; ++c) {
      if (c < 3)
        xyz.push_back(first[r * 27 + c]);
      else
        ASSERT_EQ(first[r * 27 + c], 0.0f) << r << "," << c;
    }
  EXPECT_NEAR(stddev(xyz), std::sqrt(2.0) / std::sqrt(512.0), 0.004);
  for (float b : store.values(q, "l0.bias")) ASSERT_EQ(b, 0.0f);
  // Skip layer 4: input = cat(h (485), encoding (27)); the last 24 columns zero.
  const auto skip = store.values(q, "l4.v");
  for (size_t r = 0; r < 512; ++r)
    for (size_t c = 512 - 24; c < 512; ++c) ASSERT_EQ(skip[r * 512 + c], 0.0f);
  EXPECT_NE(skip[485], 0.0f);  // the re-fed raw x column is kept
  const auto mid = store.values(q, "l2.v");
  EXPECT_NEAR(mean(mid), 0.0, 1e-3);
  EXPECT_NEAR(stddev(mid), std::sqrt(2.0) / std::sqrt(512.0), 5e-4);
  // Weight normalisation starts at g = ‖v‖ per row.
  const auto g = store.values(q, "l2.g");
  for (size_t r = 0; r < 512; r += 97) {
    double ss = 0;
    for (size_t c = 0; c < 512; ++c) ss += double(mid[r * 512 + c]) * mid[r * 512 + c];
    EXPECT_NEAR(g[r], std::sqrt(ss), 1e-5 * std::sqrt(ss));
  }
  // The initial occupancy is a ball: inside near the origin, outside far away.
  nn::Tensor x(ctx, {0.01f, 0.02f, -0.01f, 1.7f, 1.6f, 1.5f}, 2, 3, 1, "x");
  const auto y = mlp.forward(ctx, x).download(q);
  EXPECT_GT(y[0], 0.0f);
  EXPECT_LT(y[1], 0.0f);
}

TEST(NnMlpInit, DefaultInitIsPyTorchs) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const auto cfg = nn::MlpConfig::load(config_path("f_cond"));
  nn::ParameterStore store;
  nn::Mlp mlp(ctx, store, cfg);
  store.allocate(ctx);
  mlp.initialize(ctx, 7);
  for (auto [name, fan_in] : {std::pair{"l0", 73.0}, {"l1", 128.0}, {"l2", 128.0}}) {
    const double bound = 1.0 / std::sqrt(fan_in);
    for (const std::string part : {".weight", ".bias"}) {
      const auto w = store.values(q, name + part);
      double lo = 1, hi = -1;
      for (float v : w) {
        lo = std::min(lo, double(v));
        hi = std::max(hi, double(v));
      }
      EXPECT_GE(lo, -bound);
      EXPECT_LE(hi, bound);
      if (w.size() > 1000) {
        EXPECT_LT(lo, -0.95 * bound);
        EXPECT_GT(hi, 0.95 * bound);
        EXPECT_NEAR(stddev(w), bound / std::sqrt(3.0), 0.03 * bound);
      }
    }
  }
  // Same seed, same parameters; another seed, others.
  EXPECT_EQ(mlp.initial_parameters(7), mlp.initial_parameters(7));
  EXPECT_NE(mlp.initial_parameters(7), mlp.initial_parameters(8));
}

// ---- Gradient checks of whole networks -------------------------------------------------------
struct NetRun {
  std::vector<float> params, grads0, x, r;
  std::vector<float> y, dx, grads;
};

// Forward + backward on the device with outputs poisoned before the checked run.
// `tangent_dims` non-empty: the input is seeded with unit tangents (slabs 1 + T), and r covers
// every output slab; the checked input gradient is then the value slab's.
NetRun run_device(const nn::MlpConfig& cfg, size_t P, unsigned seed, const std::vector<int>& tangent_dims,
                  bool geometric_params, float x_range = 1.0f) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  nn::ParameterStore store;
  nn::Mlp mlp(ctx, store, cfg);
  store.allocate(ctx);
  NetRun run;
  if (geometric_params) {
    run.params = mlp.initial_parameters(seed);
    // Perturb so no weight is exactly zero and the shape is generic.
    const auto noise = test::random_floats(run.params.size(), seed + 9, -0.02f, 0.02f);
    for (size_t i = 0; i < run.params.size(); ++i) run.params[i] += noise[i];
  } else {
    run.params = test::random_floats(store.size(), seed, -0.6f, 0.6f);
  }
  store.upload_params(q, run.params);
  run.grads0 = test::random_floats(store.size(), seed + 1);
  run.x = test::random_floats(P * cfg.input, seed + 2, -x_range, x_range);
  const size_t S = 1 + tangent_dims.size();
  run.r = test::random_floats(P * cfg.output * S, seed + 3);
  nn::Tensor x(ctx, run.x, P, cfg.input, 1, "x");
  nn::Tensor dy(ctx, run.r, P, cfg.output, S, "dy");
  std::unique_ptr<nn::UnitTangents> seeder;
  if (!tangent_dims.empty()) seeder = std::make_unique<nn::UnitTangents>(ctx, tangent_dims);
  auto go = [&](bool keep) {
    const nn::Tensor& in = seeder ? seeder->seed(ctx, x) : x;
    const nn::Tensor& y = mlp.forward(ctx, in);
    if (!keep) poison(y);
    if (keep) run.y = y.download(q);
    const nn::Tensor& dx = mlp.backward(ctx, dy);
    if (!keep) poison(dx);
    if (keep) run.dx = dx.download(q);
  };
  go(false);
  store.grads().upload(q, run.grads0);
  go(true);
  run.grads = store.download_grads(q);
  run.dx.resize(P * cfg.input);  // the value slab
  return run;
}

HT seeded_input(const std::vector<double>& x, size_t P, size_t d, const std::vector<int>& dims) {
  HT t(P, d, 1 + dims.size());
  for (size_t i = 0; i < P * d; ++i) t.v[i] = x[i];
  for (size_t k = 0; k < dims.size(); ++k)
    for (size_t p = 0; p < P; ++p) t.at(1 + k, p, size_t(dims[k])) = 1.0;
  return t;
}

// Returns the number of elements off (0 when every check passes).
size_t full_check(const nn::MlpConfig& cfg, size_t P, unsigned seed, const std::vector<int>& dims,
                  bool geometric) {
  const NetRun run = run_device(cfg, P, seed, dims, geometric);
  std::vector<double> vars = to_double(run.params);
  const size_t np = vars.size();
  for (float v : run.x) vars.push_back(v);
  const auto rd = to_double(run.r);
  auto h = [&] {
    const std::vector<double> theta(vars.begin(), vars.begin() + long(np));
    const std::vector<double> xs(vars.begin() + long(np), vars.end());
    return mlp(cfg, theta, seeded_input(xs, P, cfg.input, dims));
  };
  const HT yref = h();
  EXPECT_EQ(run.y.size(), yref.v.size());
  for (size_t i = 0; i < run.y.size() && i < yref.v.size(); ++i)
    EXPECT_NEAR(run.y[i], yref.v[i], 1e-4 * (1 + std::fabs(yref.v[i]))) << "output " << i;
  const double step = cfg.activation == nn::ActivationKind::Softplus && cfg.beta > 10 ? 1e-6 : 1e-5;
  const auto fd = finite_differences(
      vars, 0, vars.size(), [&] { return dot(h(), rd); }, step);
  std::vector<double> dparams(np);
  for (size_t i = 0; i < np; ++i) dparams[i] = double(run.grads[i]) - double(run.grads0[i]);
  const auto cp = compare(dparams, std::vector<double>(fd.begin(), fd.begin() + long(np)), "d params");
  EXPECT_GT(cp.checked, 0u);
  size_t failed = cp.failed;
  if (failed)
    ADD_FAILURE() << failed << " of " << cp.checked << " parameter gradients off; first: " << cp.first;
  if (dims.empty()) {
    const auto cx = compare(to_double(run.dx), std::vector<double>(fd.begin() + long(np), fd.end()), "dx");
    if (cx.failed)
      ADD_FAILURE() << cx.failed << " of " << cx.checked << " input gradients off; first: " << cx.first;
    failed += cx.failed;
  }
  return failed;
}

nn::MlpConfig small(size_t input, size_t output, size_t hidden, size_t layers, std::vector<size_t> skip,
                    nn::ActivationKind act, float beta, bool wn, size_t freqs, const char* init = "default",
                    nn::ActivationKind out_act = nn::ActivationKind::Identity) {
  nn::MlpConfig c;
  c.input = input;
  c.output = output;
  c.hidden = hidden;
  c.layers = layers;
  c.skip = std::move(skip);
  c.activation = act;
  c.beta = beta;
  c.weight_norm = wn;
  c.frequencies = freqs;
  c.init = init;
  c.output_activation = out_act;
  return c;
}

TEST(NnMlpGradients, SmallNetworksInFull) {
  using K = nn::ActivationKind;
  {
    SCOPED_TRACE("PE2, 24 wide, skip at 2, weight norm, softplus(100), geometric");
    full_check(small(3, 1, 24, 3, {2}, K::Softplus, 100.0f, true, 2, "geometric"), 5, 1000, {}, true);
  }
  {
    SCOPED_TRACE("8 wide, tanh, plain, sigmoid output");
    full_check(small(5, 3, 8, 2, {}, K::Tanh, 1.0f, false, 0, "default", K::Sigmoid), 7, 1010, {}, false);
  }
  {
    SCOPED_TRACE("32 wide, softplus(1), weight norm, skip at 2 and 3, no encoding");
    full_check(small(4, 2, 32, 3, {2, 3}, K::Softplus, 1.0f, true, 0), 3, 1020, {}, false);
  }
  {
    SCOPED_TRACE("13 wide, relu, PE1");
    full_check(small(2, 4, 13, 2, {}, K::ReLU, 1.0f, false, 1), 9, 1030, {}, false);
  }
}

TEST(NnMlpTangents, JacobianMatchesFiniteDifferencesOfTheForward) {
  using K = nn::ActivationKind;
  const auto cfg = small(3, 2, 24, 3, {2}, K::Softplus, 100.0f, true, 2, "geometric");
  const size_t P = 5;
  const std::vector<int> dims = {0, 1, 2};
  const NetRun run = run_device(cfg, P, 1100, dims, true);
  const std::vector<double> theta = to_double(run.params);
  std::vector<double> xs = to_double(run.x);
  std::vector<double> got, want;
  for (size_t p = 0; p < P; ++p)
    for (int k : dims) {
      const size_t i = p * 3 + size_t(k);
      const double keep = xs[i], h = 1e-6;
      xs[i] = keep + h;
      const HT up = mlp(cfg, theta, seeded_input(xs, P, 3, {}));
      xs[i] = keep - h;
      const HT dn = mlp(cfg, theta, seeded_input(xs, P, 3, {}));
      xs[i] = keep;
      for (size_t o = 0; o < cfg.output; ++o) {
        want.push_back((up.at(0, p, o) - dn.at(0, p, o)) / (2 * h));
        got.push_back(run.y[((1 + size_t(k)) * P + p) * cfg.output + o]);  // slab 1+k
      }
    }
  EXPECT_GRAD_OK(compare(got, want, "∂out/∂x"));
}

TEST(NnMlpTangents, ParameterGradientOfALossOnTheJacobianMatchesFiniteDifferences) {
  using K = nn::ActivationKind;
  // Second order through Softplus(100), weight norm, skip and encoding: the occupancy net's shape.
  full_check(small(3, 1, 24, 3, {2}, K::Softplus, 100.0f, true, 2, "geometric"), 5, 1200, {0, 1, 2}, true);
  // A colour-like net: tangents along two of six inputs, sigmoid output.
  full_check(small(6, 3, 16, 2, {}, K::Tanh, 1.0f, true, 1, "default", K::Sigmoid), 3, 1210, {1, 4}, false);
}

TEST(NnMlpTangents, SkinningWeightsJacobianThroughTheHierarchicalSoftmax) {
  // ∂w/∂x of the reference skinning network (for the deformer's ∂LBS/∂x): MLP tangents, then
  // the softmax walk in forward mode, against finite differences of the float64 host chain.
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const auto cfg = nn::MlpConfig::load(config_path("skinning"));
  nn::ParameterStore store;
  nn::Mlp net(ctx, store, cfg);
  store.allocate(ctx);
  const auto params = test::random_floats(store.size(), 1400, -0.1f, 0.1f);
  store.upload_params(q, params);
  const auto tree = nn::KinematicTree::smplx();
  nn::HierarchicalSoftmax hs(ctx, tree, 20.0f);
  const size_t P = 3;
  const auto xv = test::random_floats(P * 3, 1401);
  nn::Tensor x(ctx, xv, P, 3, 1, "x");
  nn::UnitTangents seeder(ctx, {0, 1, 2});
  const auto w = hs.forward(ctx, net.forward(ctx, seeder.seed(ctx, x))).download(q);
  ASSERT_EQ(w.size(), 4 * P * 55);
  const auto theta = to_double(params);
  std::vector<double> xs = to_double(xv), got, want;
  for (size_t p = 0; p < P; ++p)
    for (size_t k = 0; k < 3; ++k) {
      const double keep = xs[p * 3 + k], h = 1e-6;
      xs[p * 3 + k] = keep + h;
      const HT up =
          hierarchical_softmax(nnref::mlp(cfg, theta, seeded_input(xs, P, 3, {})), tree.parents, 20.0);
      xs[p * 3 + k] = keep - h;
      const HT dn =
          hierarchical_softmax(nnref::mlp(cfg, theta, seeded_input(xs, P, 3, {})), tree.parents, 20.0);
      xs[p * 3 + k] = keep;
      for (size_t j = 0; j < 55; ++j) {
        want.push_back((up.at(0, p, j) - dn.at(0, p, j)) / (2 * h));
        got.push_back(w[((1 + k) * P + p) * 55 + j]);
      }
    }
  EXPECT_GRAD_OK(compare(got, want, "∂w/∂x"));

  // A loss on the weights and on ∂w/∂x reaches the skinning network's parameters (the reverse
  // mode of the tangent walk, then of the MLP's tangent pass), along random directions.
  const auto r = test::random_floats(4 * P * 55, 1402);
  nn::Tensor dw(ctx, r, P, 55, 4, "d weights");
  store.zero_grad(q);
  net.backward(ctx, hs.backward(ctx, dw));
  const auto grads = store.download_grads(q);
  const auto rd = to_double(r);
  const auto seeded = seeded_input(to_double(xv), P, 3, {0, 1, 2});
  for (int dir = 0; dir < 3; ++dir) {
    const auto d = test::random_floats(theta.size(), unsigned(1410 + dir));
    double g = 0, mag = 0;
    for (size_t i = 0; i < theta.size(); ++i) {
      g += double(grads[i]) * d[i];
      mag += std::fabs(double(grads[i]) * d[i]);
    }
    auto L = [&](double t) {
      auto th = theta;
      for (size_t i = 0; i < th.size(); ++i) th[i] += t * d[i];
      return dot(hierarchical_softmax(nnref::mlp(cfg, th, seeded), tree.parents, 20.0), rd);
    };
    const double h = 1e-6, fdv = (L(h) - L(-h)) / (2 * h);
    EXPECT_NEAR(g, fdv, 1e-3 * std::fabs(fdv) + 1e-5 * mag) << "direction " << dir;
  }
}

// ---- Reference-size networks along random directions ----------------------------------------
// Returns the number of directions off.
size_t directional_check(const std::string& name, size_t P, unsigned seed, const std::vector<int>& dims,
                         bool expect_pass = true) {
  SCOPED_TRACE(name + (dims.empty() ? "" : " with tangents"));
  const auto cfg = nn::MlpConfig::load(config_path(name));
  const NetRun run = run_device(cfg, P, seed, dims, cfg.init == "geometric", 0.8f);
  std::vector<double> theta = to_double(run.params);
  const auto rd = to_double(run.r);
  const auto xs = to_double(run.x);
  std::vector<double> got, want, scale;
  for (int dir = 0; dir < 3; ++dir) {
    const auto d = test::random_floats(theta.size(), seed + 50 + unsigned(dir));
    double g = 0, mag = 0;
    for (size_t i = 0; i < theta.size(); ++i) {
      const double gi = double(run.grads[i]) - double(run.grads0[i]);
      g += gi * d[i];
      mag += std::fabs(gi * d[i]);
    }
    const double h = 1e-6;
    auto L = [&](double t) {
      std::vector<double> th = theta;
      for (size_t i = 0; i < th.size(); ++i) th[i] += t * d[i];
      return dot(mlp(cfg, th, seeded_input(xs, P, cfg.input, dims)), rd);
    };
    got.push_back(g);
    want.push_back((L(h) - L(-h)) / (2 * h));
    scale.push_back(mag);
  }
  // Per direction: relative 1e−3, with an fp32 floor of 1e−5 of Σ|g_i·d_i| (the sum's size).
  size_t failed = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    const bool ok = std::fabs(got[i] - want[i]) <= 1e-3 * std::fabs(want[i]) + 1e-5 * scale[i];
    failed += !ok;
    if (expect_pass) {
      EXPECT_TRUE(ok) << "direction " << i << ": got " << got[i] << ", finite differences " << want[i];
    }
  }
  return failed;
}

TEST(NnMlpGradients, ReferenceSizeNetworksAlongRandomDirections) {
  directional_check("skinning", 3, 1300, {});
  directional_check("occupancy", 3, 1310, {});
  directional_check("occupancy", 2, 1320, {0, 1, 2});  // the normal loss's second order path
  directional_check("f_cond", 3, 1330, {});
  directional_check("f_delta", 3, 1340, {});
  directional_check("colour", 3, 1350, {});
}

TEST(NnMutation, WholeNetworkChecksCatchAWrongBackward) {
  using K = nn::ActivationKind;
  // The full check of a small net and the directional check of the occupancy net with tangents
  // must both notice a Softplus backward that loses β in f'' (only the tangent path uses f'').
  struct Guard {
    Guard() { nn::set_mutation(nn::Mutation::SoftplusSecondDerivative); }
    ~Guard() { nn::set_mutation(nn::Mutation::None); }
  };
  auto guard = std::make_unique<Guard>();
  size_t off = 0;
  {
    ::testing::ScopedTrace t(__FILE__, __LINE__, "mutated: failures expected here and reported below");
    ::testing::TestPartResultArray failures;
    {
      ::testing::ScopedFakeTestPartResultReporter reporter(
          ::testing::ScopedFakeTestPartResultReporter::INTERCEPT_ONLY_CURRENT_THREAD, &failures);
      off = full_check(small(3, 1, 24, 3, {2}, K::Softplus, 100.0f, true, 2, "geometric"), 5, 1200, {0, 1, 2},
                       true);
    }
    EXPECT_GT(failures.size(), 0);
  }
  const size_t dirs = directional_check("occupancy", 2, 1320, {0, 1, 2}, false);
  guard.reset();  // back to the correct kernels
  EXPECT_GT(off, 0u);
  EXPECT_GT(dirs, 0u);
  EXPECT_EQ(directional_check("occupancy", 2, 1320, {0, 1, 2}, false), 0u);
}

// ---- A composite: the Invertible Delta Network's forward path in one parameter store --------
TEST(NnComposite, DeltaNetworkFromTwoMlpsAnEncodingAHadamardAndAConcat) {
  // x_o = x_c + 0.1·f_delta([PE4(x) ⊙ f_cond(cond), f_cond(cond)]): two reference-size MLPs whose
  // parameters share one flat buffer (views "f_cond.*", "f_delta.*"), gradients to both
  // parameter sets, to x (full) and to the condition (full).
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const auto cfg_c = nn::MlpConfig::load(config_path("f_cond"));
  const auto cfg_d = nn::MlpConfig::load(config_path("f_delta"));
  nn::ParameterStore store;
  nn::Mlp fcond(ctx, store, cfg_c, "f_cond.");
  nn::Mlp fdelta(ctx, store, cfg_d, "f_delta.", 1);
  store.allocate(ctx);
  EXPECT_EQ(store.view("f_delta.l0.v").offset, fcond.parameter_count());
  EXPECT_EQ(store.size(), fcond.parameter_count() + fdelta.parameter_count());
  fcond.initialize(ctx, 1);
  fdelta.initialize(ctx, 2);
  auto params = store.download_params(q);
  const auto noise = test::random_floats(params.size(), 1500, -0.01f, 0.01f);
  for (size_t i = 0; i < params.size(); ++i) params[i] += noise[i];
  store.upload_params(q, params);
  nn::FrequencyEncoding pe(ctx, 3, 4);
  nn::Hadamard fuse(ctx);
  nn::Concat cat(ctx, 27, 27, 1.0f);
  nn::AddInPlace add(ctx);
  const size_t P = 3;
  const auto xv = test::random_floats(P * 3, 1501), cv = test::random_floats(P * 73, 1502);
  const auto r = test::random_floats(P * 3, 1503);
  nn::Tensor x(ctx, xv, P, 3, 1, "x_c"), cond(ctx, cv, P, 73, 1, "cond"), dy(ctx, r, P, 3, 1, "dy"), d_cond;
  store.zero_grad(q);
  const nn::Tensor& e = pe.forward(ctx, x);
  const nn::Tensor& c = fcond.forward(ctx, cond);
  const nn::Tensor& y = fdelta.forward(ctx, cat.forward(ctx, fuse.forward(ctx, e, c), c));
  const auto yv = y.download(q);
  cat.backward(ctx, fdelta.backward(ctx, dy));
  fuse.backward(ctx, cat.d_a());
  d_cond.reshape(ctx, P, 27, 1, "d f_cond out");
  d_cond.buffer().copy_from(q, cat.d_b().buffer(), P * 27);
  add.run(ctx, d_cond.buffer(), fuse.d_b().buffer(), P * 27);
  const auto dcv = fcond.backward(ctx, d_cond).download(q);
  const auto dxv = pe.backward(ctx, fuse.d_a()).download(q);
  const auto grads = store.download_grads(q);

  const auto theta0 = to_double(params);
  const size_t nc = fcond.parameter_count();
  auto host = [&](const std::vector<double>& th, const std::vector<double>& xs,
                  const std::vector<double>& cs) {
    HT hx(P, 3), hc(P, 73);
    hx.v = xs;
    hc.v = cs;
    const HT fc = nnref::mlp(cfg_c, std::vector<double>(th.begin(), th.begin() + long(nc)), hc);
    const HT fused = concat(hadamard(frequency(hx, 4), fc), fc, 1.0);
    return dot(nnref::mlp(cfg_d, std::vector<double>(th.begin() + long(nc), th.end()), fused), to_double(r));
  };
  HT hy;
  {
    HT hx(P, 3), hc(P, 73);
    hx.v = to_double(xv);
    hc.v = to_double(cv);
    const HT fc = nnref::mlp(cfg_c, std::vector<double>(theta0.begin(), theta0.begin() + long(nc)), hc);
    hy = nnref::mlp(cfg_d, std::vector<double>(theta0.begin() + long(nc), theta0.end()),
                    concat(hadamard(frequency(hx, 4), fc), fc, 1.0));
  }
  for (size_t i = 0; i < yv.size(); ++i) EXPECT_NEAR(yv[i], hy.v[i], 1e-4 * (1 + std::fabs(hy.v[i])));
  std::vector<double> xs = to_double(xv), cs = to_double(cv);
  EXPECT_GRAD_OK(compare(
      to_double(dxv), finite_differences(xs, 0, xs.size(), [&] { return host(theta0, xs, cs); }), "d x_c"));
  EXPECT_GRAD_OK(compare(
      to_double(dcv), finite_differences(cs, 0, cs.size(), [&] { return host(theta0, xs, cs); }), "d cond"));
  // Each parameter set along random directions.
  for (int part = 0; part < 2; ++part) {
    const size_t begin = part ? nc : 0, end = part ? store.size() : nc;
    const auto d = test::random_floats(end - begin, unsigned(1510 + part));
    double g = 0, mag = 0;
    for (size_t i = begin; i < end; ++i) {
      g += double(grads[i]) * d[i - begin];
      mag += std::fabs(double(grads[i]) * d[i - begin]);
    }
    const double h = 1e-6;
    auto th = theta0;
    for (size_t i = begin; i < end; ++i) th[i] = theta0[i] + h * d[i - begin];
    const double up = host(th, xs, cs);
    for (size_t i = begin; i < end; ++i) th[i] = theta0[i] - h * d[i - begin];
    const double want = (up - host(th, xs, cs)) / (2 * h);
    EXPECT_NEAR(g, want, 1e-3 * std::fabs(want) + 1e-5 * mag) << (part ? "f_delta" : "f_cond");
  }
}

}  // namespace

// set_input_gradient(false): the same parameter gradients, bit for bit, without the input
// gradient (an empty tensor back), on a net with encoding, skip and weight norm, with and without
// tangent slabs; switched back on, the input gradient returns.
TEST(NnMlp, ParameterGradientsOnlyAreTheFullBackwardsBits) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const auto cfg = nn::MlpConfig::from_json({{"input", 3},
                                             {"output", 2},
                                             {"hidden", 24},
                                             {"layers", 4},
                                             {"skip", {2}},
                                             {"weight_norm", true},
                                             {"activation", {{"type", "softplus"}, {"beta", 100}}},
                                             {"encoding", {{"type", "frequency"}, {"frequencies", 2}}}});
  for (const size_t S : {size_t(1), size_t(2)}) {
    SCOPED_TRACE("slabs " + std::to_string(S));
    nn::ParameterStore store;
    nn::Mlp mlp(ctx, store, cfg);
    store.allocate(ctx);
    store.upload_params(q, test::random_floats(store.size(), 3, -0.6f, 0.6f));
    const size_t P = 37;
    const nn::Tensor x(ctx, test::random_floats(P * 3 * S, 4, -1.0f, 1.0f), P, 3, S, "x");
    const nn::Tensor dy(ctx, test::random_floats(P * 2 * S, 5), P, 2, S, "dy");
    auto grads = [&](bool input_gradient, size_t* dx_points) {
      mlp.set_input_gradient(input_gradient);
      store.zero_grad(q);
      mlp.forward(ctx, x);
      *dx_points = mlp.backward(ctx, dy).points();
      return store.download_grads(q);
    };
    size_t full_points = 0, none_points = 1, again_points = 0;
    const auto full = grads(true, &full_points);
    const auto only = grads(false, &none_points);
    const auto again = grads(true, &again_points);
    EXPECT_EQ(full_points, P);
    EXPECT_EQ(none_points, 0u);
    EXPECT_EQ(again_points, P);
    ASSERT_EQ(full.size(), only.size());
    EXPECT_EQ(0, std::memcmp(full.data(), only.data(), full.size() * sizeof(float)));
    EXPECT_EQ(0, std::memcmp(full.data(), again.data(), full.size() * sizeof(float)));
  }
}
