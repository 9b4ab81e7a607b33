// The fast paths of nn/ (nn/gemm.hpp, kernels/nn_gemm.cl) against float64 host products, over
// odd sizes and tails, every tile, NaN-poisoned outputs; the weight gradient bit-identical across
// runs; and whole networks on the tiled and CLBlast paths against the reference path (forward,
// input and parameter gradients, with tangents). The finite-difference checks of tests/nn run
// on the default (tiled) path; CTest runs test_nn_mlp once more on the reference path.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "nn/flops.hpp"
#include "nn/gemm.hpp"
#include "nn/mlp.hpp"
#include "tests/nn/reference.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;

namespace {

struct PathGuard {  // restores the default path even on a failed assertion
  explicit PathGuard(nn::LinearPath p) { nn::set_linear_path(p); }
  ~PathGuard() { nn::set_linear_path(nn::LinearPath::Tiled); }
};

double softplus(double z, double beta) {
  const double bz = beta * z;
  return (std::max(bz, 0.0) + std::log1p(std::exp(-std::fabs(bz)))) / beta;
}

// C = (acc ? C0 : 0) + A·B + bias over an M×N×K product with A(m,k) = A[m·sam + k·sak].
std::vector<double> host_gemm(const std::vector<float>& A, size_t sam, size_t sak,
                              const std::vector<float>& B, const std::vector<float>* C0,
                              const std::vector<float>* bias, size_t bias_rows, size_t M, size_t N,
                              size_t K) {
  std::vector<double> C(M * N);
  for (size_t m = 0; m < M; ++m)
    for (size_t n = 0; n < N; ++n) {
      double s = C0 ? double((*C0)[m * N + n]) : 0.0;
      for (size_t k = 0; k < K; ++k) s += double(A[m * sam + k * sak]) * double(B[k * N + n]);
      if (bias && m < bias_rows) s += (*bias)[n];
      C[m * N + n] = s;
    }
  return C;
}

void expect_close(const std::vector<float>& got, const std::vector<double>& want, double tol,
                  const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  size_t bad = 0;
  for (size_t i = 0; i < got.size(); ++i)
    if (!(std::fabs(got[i] - want[i]) <= tol * (1 + std::fabs(want[i])))) {
      if (bad++ < 3)
        ADD_FAILURE() << what << ": element " << i << " is " << got[i] << ", expected " << want[i];
    }
  EXPECT_EQ(bad, 0u) << what;
}

const nn::GemmTile kTiles[] = {{8, 2}, {8, 1}, {4, 2}, {16, 1}, {3, 3}, {1, 1}};

}  // namespace

TEST(NnGemm, ForwardAndInputGradientShapesWithTailsEveryTile) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  nn::Gemm gemm(ctx);
  struct Shape {
    size_t M, N, K;
  };
  for (const Shape s : {Shape{1, 1, 1}, Shape{7, 3, 5}, Shape{37, 59, 27}, Shape{70, 33, 128},
                        Shape{9, 16, 1}, Shape{130, 100, 17}}) {
    for (const auto tile : kTiles) {
      SCOPED_TRACE(std::to_string(s.M) + "x" + std::to_string(s.N) + "x" + std::to_string(s.K) + " tile " +
                   std::to_string(tile.rm) + "x" + std::to_string(tile.vn));
      const unsigned seed = unsigned(s.M * 131 + s.N * 7 + s.K + tile.rm * 3 + tile.vn);
      // A with a row stride larger than K and an offset, as a tensor slice would be.
      const size_t sam = s.K + 3, a_off = 5;
      auto Ah = test::random_floats(a_off + s.M * sam, seed);
      auto Bh = test::random_floats(2 + s.K * s.N, seed + 1);
      auto bias = test::random_floats(s.N + 4, seed + 2);
      auto C0 = test::random_floats(s.M * s.N, seed + 3);
      ocl::Buffer<float> A(ctx, Ah, "A"), B(ctx, Bh, "B"), bb(ctx, bias, "bias");
      ocl::Buffer<float> C(ctx, s.M * s.N, "C"), Y(ctx, s.M * s.N, "Y");
      const std::vector<float> Ash(Ah.begin() + a_off, Ah.end()), Bsh(Bh.begin() + 2, Bh.end()),
          bsh(bias.begin() + 4, bias.end());
      const size_t bias_rows = s.M / 2 + 1;

      // Overwrite: the poisoned output is fully written; bias on the first rows only; softplus fused.
      C.poison(q);
      Y.poison(q);
      gemm.run(ctx, A, a_off, sam, 1, B, 2, C, 0, s.M, s.N, s.K, &bb, 4, bias_rows, false, &Y, 100.0f, tile);
      const auto want = host_gemm(Ash, sam, 1, Bsh, nullptr, &bsh, bias_rows, s.M, s.N, s.K);
      expect_close(C.download(q), want, 2e-5, "C");
      std::vector<double> ywant(want.size());
      for (size_t i = 0; i < want.size(); ++i) ywant[i] = softplus(want[i], 100.0);
      expect_close(Y.download(q), ywant, 2e-5, "softplus(C)");

      // Accumulate, no bias.
      C.upload(q, C0.data(), C0.size(), 0);
      gemm.run(ctx, A, a_off, sam, 1, B, 2, C, 0, s.M, s.N, s.K, nullptr, 0, 0, true, nullptr, 0.0f, tile);
      expect_close(C.download(q), host_gemm(Ash, sam, 1, Bsh, &C0, nullptr, 0, s.M, s.N, s.K), 2e-5,
                   "C += A·B");

      // Transposed A (the weight-gradient layout), through the non-split kernel.
      auto At = test::random_floats(s.K * s.M, seed + 4);
      ocl::Buffer<float> AT(ctx, At, "Aᵀ");
      C.poison(q);
      gemm.run(ctx, AT, 0, 1, s.M, B, 2, C, 0, s.M, s.N, s.K, nullptr, 0, 0, false, nullptr, 0.0f, tile);
      expect_close(C.download(q), host_gemm(At, 1, s.M, Bsh, nullptr, nullptr, 0, s.M, s.N, s.K), 2e-5,
                   "Aᵀ·B");
    }
  }
}

// The input-gradient epilogue of a layer after a Softplus (and a skip): against float64.
TEST(NnGemm, GatedInputGradientIsSoftplusBackwardAndTheSkipSplit) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  nn::Gemm gemm(ctx);
  struct Shape {
    size_t M, N, K, ga;
  };
  // ga = N (no skip), a skip split inside a vector tile and at a tile edge, tails everywhere.
  for (const Shape s :
       {Shape{37, 59, 27, 59}, Shape{70, 128, 64, 101}, Shape{9, 64, 5, 32}, Shape{5, 7, 3, 4}}) {
    for (const auto tile : {nn::GemmTile{8, 2}, nn::GemmTile{4, 1}, nn::GemmTile{0, 0}}) {
      SCOPED_TRACE(std::to_string(s.M) + "x" + std::to_string(s.N) + "x" + std::to_string(s.K) + " ga " +
                   std::to_string(s.ga) + " tile " + std::to_string(tile.rm) + "x" + std::to_string(tile.vn));
      const unsigned seed = unsigned(s.M * 7 + s.N * 3 + s.K + s.ga + tile.rm);
      const auto Ah = test::random_floats(s.M * s.K, seed);
      const auto Bh = test::random_floats(s.K * s.N, seed + 1);
      const auto zh = test::random_floats(s.M * s.ga, seed + 2, -0.05f, 0.05f);  // βz across ±5
      const size_t nb = s.N - s.ga;
      const auto e0 = test::random_floats(std::max<size_t>(s.M * nb, 1), seed + 3);
      ocl::Buffer<float> A(ctx, Ah, "dy"), B(ctx, Bh, "W"), Z(ctx, zh, "z"), Dz(ctx, s.M * s.ga, "dz");
      ocl::Buffer<float> De(ctx, e0, "de");
      const double beta = 100.0, gs = s.ga < s.N ? 1.0 / std::sqrt(2.0) : 1.0;
      const auto g = host_gemm(Ah, s.K, 1, Bh, nullptr, nullptr, 0, s.M, s.N, s.K);
      std::vector<double> want_dz(s.M * s.ga), want_de(s.M * nb);
      for (size_t m = 0; m < s.M; ++m)
        for (size_t n = 0; n < s.N; ++n) {
          const double v = gs * g[m * s.N + n];
          if (n < s.ga)
            want_dz[m * s.ga + n] = v / (1.0 + std::exp(-beta * zh[m * s.ga + n]));
          else
            want_de[m * nb + n - s.ga] = e0[m * nb + n - s.ga] + v;
        }
      Dz.poison(q);
      gemm.run_gated(ctx, A, s.K, 1, B, 0, Dz, s.M, s.N, s.K, Z, s.ga, float(beta), float(gs),
                     nb ? &De : nullptr, true, tile);
      expect_close(Dz.download(q), want_dz, 1e-5, "dz (poisoned output)");
      if (nb) {
        const auto de = De.download(q);
        expect_close(std::vector<float>(de.begin(), de.begin() + long(s.M * nb)), want_de, 1e-5, "de +=");
      }
    }
  }
}

TEST(NnGemm, SplitKWeightGradientAndColumnSumsAreRightAndBitIdenticalAcrossRuns) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  nn::Gemm gemm(ctx);
  struct Shape {
    size_t M, N, K;
  };
  // K past one chunk (4096) and not a multiple of the block; M, N with tails; K = 1.
  // Both weight-gradient kernels (the grouped one for GPUs, the chunked one for CPUs).
  for (const auto kernel : {nn::WeightGradientKernel::Grouped, nn::WeightGradientKernel::Chunked})
    for (const Shape s : {Shape{3, 27, 1}, Shape{59, 128, 9001}, Shape{17, 33, 4097}, Shape{1, 1, 100},
                          Shape{64, 48, 20000}, Shape{20, 40, 40000}}) {
      nn::set_weight_gradient_kernel(static_cast<int>(kernel));
      for (const auto tile :
           {nn::GemmTile{8, 2}, nn::GemmTile{4, 1}, nn::GemmTile{4, 4}, nn::GemmTile{0, 0}}) {
        SCOPED_TRACE(nn::weight_gradient_kernel_name(kernel) + " " + std::to_string(s.M) + "x" +
                     std::to_string(s.N) + "x" + std::to_string(s.K) + " tile " + std::to_string(tile.rm) +
                     "x" + std::to_string(tile.vn));
        const unsigned seed = unsigned(s.M * 17 + s.N * 5 + s.K + tile.rm);
        auto dy = test::random_floats(s.K * s.M, seed);  // K rows × M outputs
        auto x = test::random_floats(s.K * s.N, seed + 1);
        auto G0 = test::random_floats(s.M * s.N + 3, seed + 2);
        ocl::Buffer<float> Dy(ctx, dy, "dy"), X(ctx, x, "x"), G(ctx, s.M * s.N + 3, "grads");
        const auto want = host_gemm(dy, 1, s.M, x, nullptr, nullptr, 0, s.M, s.N, s.K);
        const double tol = 1e-5 * std::sqrt(double(s.K));
        G.poison(q);
        gemm.run_splitk(ctx, Dy, 1, s.M, X, G, 3, s.M, s.N, s.K, false, tile);
        auto got = G.download(q);
        const std::vector<float> first(got.begin() + 3, got.end());
        expect_close(first, want, tol, "dW (poisoned output)");
        // Bit-identical on a second run.
        G.poison(q);
        gemm.run_splitk(ctx, Dy, 1, s.M, X, G, 3, s.M, s.N, s.K, false, tile);
        auto again = G.download(q);
        EXPECT_EQ(0, std::memcmp(got.data() + 3, again.data() + 3, s.M * s.N * sizeof(float)))
            << "run to run";
        // Accumulate into existing gradients.
        G.upload(q, G0.data(), G0.size(), 0);
        gemm.run_splitk(ctx, Dy, 1, s.M, X, G, 3, s.M, s.N, s.K, true, tile);
        got = G.download(q);
        std::vector<double> acc(want.size());
        for (size_t i = 0; i < want.size(); ++i) acc[i] = want[i] + G0[3 + i];
        expect_close(std::vector<float>(got.begin() + 3, got.end()), acc, tol, "dW += ");
        EXPECT_EQ(got[0], G0[0]);  // nothing before the offset is touched
        // The bias gradient fused into the same pass: column sums of dy over the first rows (< K),
        // added to what is there; dW unchanged; bit-identical on a rerun.
        {
          const size_t brows = s.K - s.K / 3;
          const auto b0 = test::random_floats(s.M + 2, seed + 5);
          ocl::Buffer<float> Bias(ctx, b0, "bias grad");
          G.poison(q);
          gemm.run_splitk(ctx, Dy, 1, s.M, X, G, 3, s.M, s.N, s.K, false, tile, &Bias, 2, brows);
          const auto gb = Bias.download(q);
          std::vector<double> wantb(s.M);
          for (size_t n = 0; n < s.M; ++n) {
            wantb[n] = b0[2 + n];
            for (size_t r = 0; r < brows; ++r) wantb[n] += dy[r * s.M + n];
          }
          expect_close(std::vector<float>(gb.begin() + 2, gb.end()), wantb, 1e-5 * std::sqrt(double(s.K)),
                       "fused bias gradient");
          EXPECT_EQ(gb[0], b0[0]);
          EXPECT_EQ(gb[1], b0[1]);
          const auto gw = G.download(q);
          expect_close(std::vector<float>(gw.begin() + 3, gw.end()), want, 1e-5 * std::sqrt(double(s.K)),
                       "dW beside the fused bias gradient");
          Bias.upload(q, b0.data(), b0.size(), 0);
          gemm.run_splitk(ctx, Dy, 1, s.M, X, G, 3, s.M, s.N, s.K, false, tile, &Bias, 2, brows);
          EXPECT_EQ(0, std::memcmp(gb.data(), Bias.download(q).data(), gb.size() * sizeof(float)))
              << "run to run";
        }
      }
      // Column sums of dy over the first rows (the bias gradient).
      const size_t rows = s.K - s.K / 3;
      auto dy = test::random_floats(s.K * s.M, unsigned(s.K));
      ocl::Buffer<float> Dy(ctx, dy, "dy"), out(ctx, s.M, "bias grad");
      out.poison(q);
      gemm.column_sums(ctx, Dy, rows, s.M, out, 0, false);
      std::vector<double> want(s.M, 0.0);
      for (size_t r = 0; r < rows; ++r)
        for (size_t n = 0; n < s.M; ++n) want[n] += dy[r * s.M + n];
      expect_close(out.download(q), want, 1e-5 * std::sqrt(double(s.K)), "column sums");
    }
  nn::set_weight_gradient_kernel(-1);
}

namespace {

struct PathRun {
  std::vector<float> y, dx, grads;
};

PathRun run_path(nn::LinearPath path, const nn::MlpConfig& cfg, size_t P, const std::vector<int>& dims,
                 unsigned seed) {
  PathGuard guard(path);
  auto& ctx = test::context();
  auto& q = ctx.queue();
  nn::ParameterStore store;
  nn::Mlp mlp(ctx, store, cfg);
  store.allocate(ctx);
  auto params = mlp.initial_parameters(seed);
  const auto noise = test::random_floats(params.size(), seed + 1, -0.05f, 0.05f);
  for (size_t i = 0; i < params.size(); ++i) params[i] += noise[i];
  store.upload_params(q, params);
  const auto g0 = test::random_floats(store.size(), seed + 2);
  store.grads().upload(q, g0.data(), g0.size(), 0);
  nn::Tensor x(ctx, test::random_floats(P * cfg.input, seed + 3, -0.8f, 0.8f), P, cfg.input, 1, "x");
  const size_t S = 1 + dims.size();
  nn::Tensor dy(ctx, test::random_floats(P * cfg.output * S, seed + 4), P, cfg.output, S, "dy");
  std::unique_ptr<nn::UnitTangents> seeder;
  if (!dims.empty()) seeder = std::make_unique<nn::UnitTangents>(ctx, dims);
  const nn::Tensor& in = seeder ? seeder->seed(ctx, x) : x;
  PathRun r;
  r.y = mlp.forward(ctx, in).download(q);
  r.dx = mlp.backward(ctx, dy).download(q);
  r.grads = store.download_grads(q);
  return r;
}

void compare_paths(const PathRun& ref, const PathRun& got, double tol, const std::string& what) {
  auto cmp = [&](const std::vector<float>& a, const std::vector<float>& b, const char* name) {
    ASSERT_EQ(a.size(), b.size());
    double scale = 0;
    for (float v : a) scale = std::max(scale, double(std::fabs(v)));
    size_t bad = 0;
    for (size_t i = 0; i < a.size(); ++i)
      if (!(std::fabs(a[i] - b[i]) <= tol * (std::fabs(a[i]) + 1e-3 * scale + 1e-6)))
        if (bad++ < 3)
          ADD_FAILURE() << what << " " << name << "[" << i << "]: " << b[i] << " vs reference " << a[i];
    EXPECT_EQ(bad, 0u) << what << " " << name;
  };
  cmp(ref.y, got.y, "y");
  cmp(ref.dx, got.dx, "dx");
  cmp(ref.grads, got.grads, "grads");
}

}  // namespace

TEST(NnGemmPaths, WholeNetworksAgreeWithTheReferencePath) {
  using K = nn::ActivationKind;
  struct Case {
    const char* name;
    nn::MlpConfig cfg;
    size_t P;
    std::vector<int> dims;
  };
  auto make = [](size_t in, size_t out, size_t hidden, size_t layers, std::vector<size_t> skip, bool wn,
                 size_t freqs, K act) {
    nn::MlpConfig c;
    c.input = in;
    c.output = out;
    c.hidden = hidden;
    c.layers = layers;
    c.skip = std::move(skip);
    c.weight_norm = wn;
    c.frequencies = freqs;
    c.activation = act;
    c.beta = act == K::Softplus ? 100.0f : 1.0f;
    return c;
  };
  const std::vector<Case> cases = {
      {"skinning-like 3→37×3→59, WN", make(3, 59, 37, 3, {}, true, 0, K::Softplus), 301, {}},
      {"occupancy-like PE4 → 64×4 skip 2 → 1, WN, tangents",
       make(3, 1, 64, 4, {2}, true, 4, K::Softplus),
       77,
       {0, 1, 2}},
      {"f_cond-like 73→128×2→27 plain", make(73, 27, 128, 2, {}, false, 0, K::Softplus), 129, {}},
      {"colour-like PE10 → 160×3 skip 2 → 3, tanh", make(6, 3, 160, 3, {2}, true, 10, K::Tanh), 45, {}},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    const auto ref = run_path(nn::LinearPath::Reference, c.cfg, c.P, c.dims, 77);
    const auto tiled = run_path(nn::LinearPath::Tiled, c.cfg, c.P, c.dims, 77);
    compare_paths(ref, tiled, 2e-3, "tiled");
    const auto tiled2 = run_path(nn::LinearPath::Tiled, c.cfg, c.P, c.dims, 77);
    EXPECT_EQ(tiled.grads, tiled2.grads) << "tiled gradients differ between two runs";
    EXPECT_EQ(tiled.y, tiled2.y);
    const auto blas = run_path(nn::LinearPath::Clblast, c.cfg, c.P, c.dims, 77);
    compare_paths(ref, blas, 2e-3, "clblast");
  }
}

TEST(NnFlops, TheConventionOnTheReferenceNetworks) {
  // 2·in·out per Linear per point; forward + backward = 3 × forward.
  nn::MlpConfig skin;
  skin.input = 3;
  skin.output = 59;
  skin.hidden = 128;
  skin.layers = 5;
  const auto f = nn::mlp_flops(skin);
  EXPECT_DOUBLE_EQ(f.forward(), 2.0 * (3 * 128 + 4 * 128 * 128 + 128 * 59));
  EXPECT_DOUBLE_EQ(f.forward_backward(), 3.0 * f.forward());
  nn::MlpConfig occ = skin;
  occ.output = 1;
  occ.hidden = 512;
  occ.layers = 8;
  occ.skip = {4};
  occ.frequencies = 4;
  // 27→512, 512×512 ×2, 512→485, 512(=485+27)→512 ×4, 512→1
  EXPECT_DOUBLE_EQ(nn::mlp_flops(occ).forward(),
                   2.0 * (27 * 512 + 2 * 512 * 512 + 512 * 485 + 4 * 512 * 512 + 512 * 1));
}
