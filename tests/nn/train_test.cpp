// Training: Adam against a float64 host Adam, gradient clipping, an 8×128 occupancy MLP that
// learns a torus (IoU on a held-out set balanced inside/outside near the surface), bit-identical
// repeated runs, save → load → continue equal to an uninterrupted run, and every corrupt
// checkpoint a clear error.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <random>

#include "host/base/sha256.hpp"
#include "nn/checkpoint.hpp"
#include "nn/jacobian.hpp"
#include "nn/loss.hpp"
#include "nn/mlp.hpp"
#include "nn/optimizer.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;

namespace {

// ---- Adam ------------------------------------------------------------------------------------
TEST(NnAdam, MatchesAFloat64HostAdamWithGroupsAndClipping) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  for (float clip : {0.0f, 0.5f}) {
    SCOPED_TRACE("clip " + std::to_string(clip));
    nn::ParameterStore store;
    store.declare("a", 37, 0);
    store.declare("b", 70, 1);
    store.declare("c", 5, 0);
    store.allocate(ctx);
    const size_t N = store.size();
    auto p = test::random_floats(N, 1), grads_seed = test::random_floats(N, 2);
    store.upload_params(q, p);
    nn::AdamOptions o;
    o.lr = 1e-2f;
    o.clip_norm = clip;
    nn::Adam adam(ctx, store, o);
    adam.set_group_lr(1, 3e-2f);
    std::vector<double> hp(p.begin(), p.end()), hm(N, 0), hv(N, 0);
    for (int t = 1; t <= 4; ++t) {
      auto g = test::random_floats(N, unsigned(10 + t), -2.0f, 2.0f);
      store.grads().upload(q, g);
      adam.step(ctx);
      double ss = 0;
      for (float x : g) ss += double(x) * x;
      const double c = clip > 0 ? std::min(1.0, clip / (std::sqrt(ss) + 1e-6)) : 1.0;
      if (clip > 0) {
        EXPECT_NEAR(adam.last_grad_norm(ctx), std::sqrt(ss), 1e-5 * std::sqrt(ss));
      }
      for (size_t i = 0; i < N; ++i) {
        const double lr = (i >= 37 && i < 107) ? 3e-2 : 1e-2;
        const double gi = c * g[i];
        hm[i] = 0.9 * hm[i] + 0.1 * gi;
        hv[i] = 0.999 * hv[i] + 0.001 * gi * gi;
        const double mh = hm[i] / (1 - std::pow(0.9, t)), vh = hv[i] / (1 - std::pow(0.999, t));
        hp[i] -= lr * mh / (std::sqrt(vh) + 1e-8);
      }
    }
    const auto got = store.download_params(q);
    for (size_t i = 0; i < N; ++i) ASSERT_NEAR(got[i], hp[i], 2e-6 * (1 + std::fabs(hp[i]))) << i;
    EXPECT_EQ(adam.steps(), 4u);
  }
}

// ---- The torus -------------------------------------------------------------------------------
constexpr double kR = 0.5, kr = 0.22;  // torus in the xz plane around y

double torus_sdf(double x, double y, double z) {
  const double a = std::sqrt(x * x + z * z) - kR;
  return std::sqrt(a * a + y * y) - kr;
}

// A point near the surface: a surface sample moved along its normal by `offset`.
void near_surface(std::mt19937& rng, double offset, float* out) {
  std::uniform_real_distribution<double> ang(0, 2 * M_PI);
  const double u = ang(rng), v = ang(rng);
  const double nx = std::cos(v) * std::cos(u), ny = std::sin(v), nz = std::cos(v) * std::sin(u);
  const double rr = kr + offset;
  out[0] = float(kR * std::cos(u) + rr * nx);
  out[1] = float(rr * ny);
  out[2] = float(kR * std::sin(u) + rr * nz);
}

// The training batch of a step: deterministic from (seed, step). Half near the surface
// (offset N(0, 0.04)), half uniform in [−1, 1]³; label 1 inside.
void batch(unsigned seed, std::uint64_t step, size_t n, std::vector<float>& x, std::vector<float>& label) {
  std::mt19937 rng(seed * 7919u + unsigned(step));
  std::normal_distribution<double> off(0.0, 0.04);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  x.resize(n * 3);
  label.resize(n);
  for (size_t i = 0; i < n; ++i) {
    if (i % 2 == 0) {
      near_surface(rng, off(rng), &x[i * 3]);
    } else {
      for (int k = 0; k < 3; ++k) x[i * 3 + k] = float(uni(rng));
    }
    label[i] = torus_sdf(x[i * 3], x[i * 3 + 1], x[i * 3 + 2]) < 0 ? 1.0f : 0.0f;
  }
}

struct Occupancy {
  Occupancy(ocl::Context& ctx, const nn::MlpConfig& cfg, std::uint64_t seed, float lr)
      : mlp(ctx, store, cfg), loss(ctx, nn::LossKind::BCEWithLogits) {
    store.allocate(ctx);
    mlp.initialize(ctx, seed);
    nn::AdamOptions o;
    o.lr = lr;
    adam = std::make_unique<nn::Adam>(ctx, store, o);
  }
  float train_step(ocl::Context& ctx, unsigned data_seed, size_t n) {
    std::vector<float> xs, ls;
    batch(data_seed, adam->steps(), n, xs, ls);
    x.reshape(ctx, n, 3, 1, "points");
    y.reshape(ctx, n, 1, 1, "labels");
    x.upload(ctx.queue(), xs);
    y.upload(ctx.queue(), ls);
    store.zero_grad(ctx.queue());
    const nn::Tensor& logits = mlp.forward(ctx, x);
    const float value = loss.forward(ctx, {&logits, &y, nullptr, nullptr});
    mlp.backward(ctx, loss.backward(ctx));
    adam->step(ctx);
    return value;
  }
  nn::ParameterStore store;
  nn::Mlp mlp;
  nn::Loss loss;
  std::unique_ptr<nn::Adam> adam;
  nn::Tensor x, y;
};

nn::MlpConfig occupancy_128() {
  auto j = nn::MlpConfig::load(std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / "nn/configs/occupancy.json")
               .to_json();
  j["hidden"] = 128;
  return nn::MlpConfig::from_json(j);
}

TEST(NnTraining, OccupancyMlpLearnsATorus) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const auto cfg = occupancy_128();
  ASSERT_EQ(cfg.layers, 8u);
  ASSERT_EQ(cfg.hidden, 128u);
  const size_t kSteps = 200, kBatch = 1024;
  Occupancy net(ctx, cfg, 42, 3e-3f);
  const auto t0 = std::chrono::steady_clock::now();
  float first = 0, last = 0;
  for (size_t s = 0; s < kSteps; ++s) {
    const float l = net.train_step(ctx, 5, kBatch);
    if (s == 0) first = l;
    last = l;
  }
  q.finish();
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // Held out: 1000 inside and 1000 outside, all within 0.1 of the surface (|offset| ≥ 0.003).
  std::mt19937 rng(99991);
  std::uniform_real_distribution<double> mag(0.003, 0.1);
  std::vector<float> hx;
  std::vector<int> inside;
  for (int i = 0; i < 2000; ++i) {
    float p[3];
    const double o = (i % 2 ? 1 : -1) * mag(rng);
    near_surface(rng, o, p);
    hx.insert(hx.end(), p, p + 3);
    inside.push_back(torus_sdf(p[0], p[1], p[2]) < 0);
  }
  nn::Tensor x(ctx, hx, 2000, 3, 1, "held out");
  const auto logits = net.mlp.forward(ctx, x).download(q);
  size_t tp = 0, fp = 0, fn = 0, n_in = 0;
  for (size_t i = 0; i < logits.size(); ++i) {
    const bool pred = logits[i] > 0;
    n_in += inside[i];
    tp += pred && inside[i];
    fp += pred && !inside[i];
    fn += !pred && inside[i];
  }
  EXPECT_EQ(n_in, 1000u);
  const double iou = double(tp) / double(tp + fp + fn);
  std::printf("torus: %zu steps of %zu points in %.2f s, BCE %.4f -> %.4f, held-out IoU %.4f\n", kSteps,
              kBatch, secs, first, last, iou);
  EXPECT_GE(iou, 0.9);
  EXPECT_LT(last, 0.5f * first);
}

TEST(NnTraining, ALossOnTheJacobianTrainsTheOccupancyNetwork) {
  // Normal-style supervision only: MSE between ∂occ/∂x (the tangent pass) and the gradient of a
  // target field, 1 − 4‖x − c‖², no loss on the value. It must train through the second-order
  // path (Softplus(100) f'' and the tangent rows of every weight gradient).
  auto& ctx = test::context();
  auto& q = ctx.queue();
  auto j = occupancy_128().to_json();
  j["hidden"] = 32;
  j["layers"] = 4;
  j["skip"] = {2};
  const auto cfg = nn::MlpConfig::from_json(j);
  nn::ParameterStore store;
  nn::Mlp mlp(ctx, store, cfg);
  store.allocate(ctx);
  mlp.initialize(ctx, 1);
  nn::AdamOptions o;
  o.lr = 3e-3f;
  nn::Adam adam(ctx, store, o);
  nn::Loss mse(ctx, nn::LossKind::MSE);
  nn::UnitTangents seeder(ctx, {0, 1, 2});
  const size_t P = 257;
  const float c[3] = {0.2f, -0.1f, 0.15f};
  nn::Tensor x(ctx, P, 3, 1, "x"), target(ctx, 3 * P, 1, 1, "target gradient"), value, jac, d_out;
  float first = 0, last = 0;
  for (int step = 0; step < 80; ++step) {
    const auto xs = test::random_floats(P * 3, unsigned(2000 + step), -0.6f, 0.6f);
    std::vector<float> g(3 * P);
    for (size_t k = 0; k < 3; ++k)
      for (size_t p = 0; p < P; ++p) g[k * P + p] = -8.0f * (xs[p * 3 + k] - c[k]);
    x.upload(q, xs);
    target.upload(q, g);
    store.zero_grad(q);
    const nn::Tensor& out = mlp.forward(ctx, seeder.seed(ctx, x));
    nn::split_tangents(ctx, out, value, jac);
    const float l = mse.forward(ctx, {&jac, &target, nullptr, nullptr});
    nn::join_tangents(ctx, nullptr, mse.backward(ctx), P, d_out);
    mlp.backward(ctx, d_out);
    adam.step(ctx);
    if (step == 0) first = l;
    last = l;
  }
  std::printf("normal loss: MSE of ∂occ/∂x %.4f -> %.4f in 80 steps\n", first, last);
  EXPECT_LT(last, 0.1f * first);
}

TEST(NnTraining, ANormalLossTrainsTheOccupancyNetwork) {
  // The reference's face-normal loss without the deformer: n = normalize(∇occ) from the tangent
  // pass, MSE against the normals of a ball around c (occupancy falls outward, so ∇occ points in).
  auto& ctx = test::context();
  auto& q = ctx.queue();
  auto j = occupancy_128().to_json();
  j["hidden"] = 32;
  j["layers"] = 4;
  j["skip"] = {2};
  const auto cfg = nn::MlpConfig::from_json(j);
  nn::ParameterStore store;
  nn::Mlp mlp(ctx, store, cfg);
  store.allocate(ctx);
  mlp.initialize(ctx, 1);
  nn::AdamOptions o;
  o.lr = 3e-3f;
  nn::Adam adam(ctx, store, o);
  nn::Loss mse(ctx, nn::LossKind::MSE);
  nn::UnitTangents seeder(ctx, {0, 1, 2});
  nn::L2Normalize normalize(ctx, 3);
  const size_t P = 257;
  const float c[3] = {0.3f, -0.2f, 0.1f};
  nn::Tensor x(ctx, P, 3, 1, "x"), target(ctx, P, 3, 1, "target normals"), value, jac, grad, d_jac, d_out;
  float first = 0, last = 0;
  for (int step = 0; step < 100; ++step) {
    const auto xs = test::random_floats(P * 3, unsigned(3000 + step), -0.7f, 0.7f);
    std::vector<float> n(3 * P);
    for (size_t p = 0; p < P; ++p) {
      double d[3], len = 0;
      for (int k = 0; k < 3; ++k) {
        d[k] = xs[p * 3 + k] - c[k];
        len += d[k] * d[k];
      }
      for (int k = 0; k < 3; ++k) n[p * 3 + k] = float(-d[k] / std::sqrt(len));
    }
    x.upload(q, xs);
    target.upload(q, n);
    store.zero_grad(q);
    nn::split_tangents(ctx, mlp.forward(ctx, seeder.seed(ctx, x)), value, jac);
    nn::slabs_to_rows(ctx, jac, P, grad);  // P × 3: ∇occ per point
    const float l = mse.forward(ctx, {&normalize.forward(ctx, grad), &target, nullptr, nullptr});
    nn::rows_to_slabs(ctx, normalize.backward(ctx, mse.backward(ctx)), 3, d_jac);
    nn::join_tangents(ctx, nullptr, d_jac, P, d_out);
    mlp.backward(ctx, d_out);
    adam.step(ctx);
    if (step == 0) first = l;
    last = l;
  }
  std::printf("normal loss: MSE of normalize(∇occ) %.4f -> %.4f in 100 steps\n", first, last);
  EXPECT_LT(last, 0.2f * first);
}

// ---- Determinism and checkpoints -------------------------------------------------------------
std::vector<float> train(Occupancy& net, size_t steps) {
  auto& ctx = test::context();
  for (size_t s = 0; s < steps; ++s) net.train_step(ctx, 11, 515);  // odd batch: every tail
  return net.store.download_params(ctx.queue());
}

bool bit_identical(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

nn::MlpConfig small_occupancy() {
  auto j = occupancy_128().to_json();
  j["hidden"] = 64;
  j["layers"] = 4;
  j["skip"] = {2};
  return nn::MlpConfig::from_json(j);
}

TEST(NnTraining, TwoIdenticalRunsGiveBitIdenticalParameters) {
  auto& ctx = test::context();
  const auto cfg = occupancy_128();
  Occupancy a(ctx, cfg, 42, 2e-3f), b(ctx, cfg, 42, 2e-3f);
  const auto init = a.store.download_params(ctx.queue());
  const auto pa = train(a, 12), pb = train(b, 12);
  EXPECT_FALSE(bit_identical(init, pa)) << "training changed nothing";
  EXPECT_TRUE(bit_identical(pa, pb));
  // And the optimiser state too.
  EXPECT_TRUE(bit_identical(a.adam->m().download(ctx.queue()), b.adam->m().download(ctx.queue())));
  EXPECT_TRUE(bit_identical(a.adam->v().download(ctx.queue()), b.adam->v().download(ctx.queue())));
}

std::string trained_hash() {
  Occupancy net(test::context(), occupancy_128(), 42, 2e-3f);
  const auto p = train(net, 6);
  return to_hex(sha256(p.data(), p.size() * sizeof(float)));
}

// Run in a child process by the next test (PoCL reads its thread count at start-up).
TEST(NnTraining, DISABLED_ProbePrintsTheTrainedParameterHash) {
  std::printf("params-sha256=%s\n", trained_hash().c_str());
}

TEST(NnTraining, BitIdenticalAcrossPoclThreadCounts) {
  if (test::context().device().is_gpu()) GTEST_SKIP() << "PoCL thread counts only";
  const std::string here = trained_hash();
  const std::string self = std::filesystem::read_symlink("/proc/self/exe").string();
  for (const char* threads : {"1", "2"}) {
    std::string out;
    const int status =
        test::run_command(std::string("POCL_MAX_PTHREAD_COUNT=") + threads + " '" + self +
                              "' --gtest_also_run_disabled_tests"
                              " --gtest_filter=NnTraining.DISABLED_ProbePrintsTheTrainedParameterHash",
                          out);
    ASSERT_EQ(status, 0) << out;
    EXPECT_NE(out.find("params-sha256=" + here), std::string::npos)
        << "POCL_MAX_PTHREAD_COUNT=" << threads << ": " << out;
  }
}

TEST(NnCheckpoint, SaveLoadContinueEqualsAnUninterruptedRun) {
  auto& ctx = test::context();
  const auto cfg = small_occupancy();
  const auto dir = test::temp_dir("nn-ckpt");
  const auto file = dir / "occ.ckpt";
  Occupancy straight(ctx, cfg, 3, 2e-3f);
  const auto want = train(straight, 16);
  {
    Occupancy first(ctx, cfg, 3, 2e-3f);
    train(first, 8);
    nn::save_checkpoint(ctx, file, first.store, *first.adam, cfg.to_json());
  }
  // Only the checkpoint is left in the directory: the temporary was renamed.
  size_t entries = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) entries += e.path() == file ? 1 : 100;
  EXPECT_EQ(entries, 1u);
  Occupancy resumed(ctx, cfg, 999, 2e-3f);  // another init: everything must come from the file
  EXPECT_EQ(nn::load_checkpoint(ctx, file, resumed.store, *resumed.adam, cfg.to_json()), 8u);
  EXPECT_EQ(resumed.adam->steps(), 8u);
  const auto got = train(resumed, 8);
  EXPECT_TRUE(bit_identical(got, want));
}

TEST(NnCheckpoint, EveryCorruptOrMismatchedFileIsAClearError) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const auto cfg = small_occupancy();
  const auto dir = test::temp_dir("nn-ckpt-bad");
  const auto good = dir / "good.ckpt";
  Occupancy net(ctx, cfg, 5, 1e-3f);
  train(net, 2);
  nn::save_checkpoint(ctx, good, net.store, *net.adam, cfg.to_json());
  std::vector<char> bytes;
  {
    std::ifstream is(good, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(is), std::istreambuf_iterator<char>());
  }
  ASSERT_GT(bytes.size(), 1000u);
  std::uint64_t hsize = 0;
  std::memcpy(&hsize, bytes.data() + 16, 8);

  Occupancy target(ctx, cfg, 6, 1e-3f);
  const auto before = target.store.download_params(q);
  int n = 0;
  auto expect_error = [&](const std::vector<char>& content, const std::string& needle, const nn::MlpConfig& c,
                          nn::ParameterStore* store = nullptr, nn::Adam* adam = nullptr) {
    const auto f = dir / ("bad" + std::to_string(n++) + ".ckpt");
    {
      std::ofstream os(f, std::ios::binary);
      os.write(content.data(), std::streamsize(content.size()));
    }
    try {
      nn::load_checkpoint(ctx, f, store ? *store : target.store, adam ? *adam : *target.adam, c.to_json());
      ADD_FAILURE() << "loaded a bad file expecting '" << needle << "'";
    } catch (const nn::CheckpointError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(f.string()), std::string::npos) << "the error does not name the file: " << msg;
      EXPECT_NE(msg.find(needle), std::string::npos) << msg;
    }
  };
  // Truncations anywhere: inside the magic, the fixed header, the JSON, the payload, the digest.
  for (size_t len : {size_t(0), size_t(5), size_t(20), size_t(24 + hsize / 2), size_t(24 + hsize + 100),
                     bytes.size() - 33, bytes.size() - 1}) {
    SCOPED_TRACE("truncated to " + std::to_string(len));
    std::vector<char> cut(bytes.begin(), bytes.begin() + long(len));
    expect_error(cut, "truncated", cfg);
  }
  auto flipped = bytes;
  flipped[24 + hsize + 1234] ^= 0x10;  // a parameter bit
  expect_error(flipped, "checksum", cfg);
  flipped = bytes;
  flipped[bytes.size() - 3] ^= 0x01;  // the digest
  expect_error(flipped, "checksum", cfg);
  auto wrong = bytes;
  wrong[0] = 'X';
  expect_error(wrong, "not a ctrlavatar checkpoint", cfg);
  wrong = bytes;
  wrong[8] = 2;
  expect_error(wrong, "version 2", cfg);
  auto header = bytes;
  header[24] = '#';  // the JSON's opening brace
  expect_error(header, "corrupt header", cfg);
  auto longer = bytes;
  longer.push_back(0);
  expect_error(longer, "trailing bytes", cfg);
  {
    // A header nested 10⁵ deep is refused before it is parsed (comparing it would recurse).
    const std::string deep = std::string(100000, '[') + std::string(100000, ']');
    std::vector<char> nested(bytes.begin(), bytes.begin() + 16);
    const std::uint64_t deep_size = deep.size();
    nested.resize(24);
    std::memcpy(nested.data() + 16, &deep_size, 8);
    nested.insert(nested.end(), deep.begin(), deep.end());
    nested.resize(nested.size() + 32, 0);  // a digest
    expect_error(nested, "JSON nests deeper than 512 levels", cfg);
  }
  // A model with another config.
  auto other = cfg;
  other.beta = 50.0f;
  expect_error(bytes, "config differs", other);
  // A model whose tensors do not fit, given the file's own config: the tensor is named.
  {
    auto j = cfg.to_json();
    j["hidden"] = 48;
    const auto wider = nn::MlpConfig::from_json(j);
    nn::ParameterStore store;
    nn::Mlp mlp(ctx, store, wider);
    store.allocate(ctx);
    nn::Adam adam(ctx, store);
    expect_error(bytes, "tensor 'l0.v' has 1728 elements in the file, the model needs 1296", cfg, &store,
                 &adam);
  }
  {
    nn::ParameterStore store;
    nn::Mlp mlp(ctx, store, cfg, "", /*group=*/1);
    store.allocate(ctx);
    nn::Adam adam(ctx, store);
    expect_error(bytes, "tensor 'l0.v' is in parameter group 0 in the file, the model has group 1", cfg,
                 &store, &adam);
  }
  {
    nn::ParameterStore store;
    nn::Mlp mlp(ctx, store, cfg);
    store.declare("extra", 7);
    store.allocate(ctx);
    nn::Adam adam(ctx, store);
    expect_error(bytes, "tensor 'extra' of the model is missing", cfg, &store, &adam);
  }
  {
    const auto missing = dir / "does-not-exist.ckpt";
    try {
      nn::load_checkpoint(ctx, missing, target.store, *target.adam, cfg.to_json());
      ADD_FAILURE() << "loaded a missing file";
    } catch (const nn::CheckpointError& e) {
      EXPECT_NE(std::string(e.what()).find(missing.string()), std::string::npos) << e.what();
    }
  }
  // Failed loads changed nothing; the good file still loads.
  EXPECT_TRUE(bit_identical(target.store.download_params(q), before));
  EXPECT_EQ(target.adam->steps(), 0u);
  EXPECT_EQ(nn::load_checkpoint(ctx, good, target.store, *target.adam, cfg.to_json()), 2u);
  EXPECT_TRUE(bit_identical(target.store.download_params(q), net.store.download_params(q)));
}

}  // namespace
