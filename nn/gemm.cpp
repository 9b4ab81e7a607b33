#include "nn/gemm.hpp"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include <clblast.h>

#include "host/base/errors.hpp"
#include "host/ocl/cl_error.hpp"
#include "nn/kernels.hpp"
#include "nn/profile.hpp"

namespace ctrlavatar::nn {

namespace {

LinearPath path_from_env() {
  const char* e = std::getenv("CTRLAVATAR_NN_PATH");
  if (!e || !*e) return LinearPath::Tiled;
  if (std::strcmp(e, "reference") == 0) return LinearPath::Reference;
  if (std::strcmp(e, "tiled") == 0) return LinearPath::Tiled;
  if (std::strcmp(e, "clblast") == 0) return LinearPath::Clblast;
  throw ArgumentError(std::string("CTRLAVATAR_NN_PATH='") + e + "' (reference, tiled, clblast)");
}

std::atomic<int>& path_override() {
  static std::atomic<int> p{-1};
  return p;
}

std::atomic<int>& wgrad_override() {
  static std::atomic<int> k{-1};
  return k;
}

int wgrad_from_env() {
  const char* e = std::getenv("CTRLAVATAR_NN_WGRAD");
  if (!e || !*e) return -1;
  if (std::strcmp(e, "grouped") == 0) return static_cast<int>(WeightGradientKernel::Grouped);
  if (std::strcmp(e, "chunked") == 0) return static_cast<int>(WeightGradientKernel::Chunked);
  throw ArgumentError(std::string("CTRLAVATAR_NN_WGRAD='") + e + "' (grouped, chunked)");
}

size_t ceil_div(size_t a, size_t b) { return (a + b - 1) / b; }

constexpr size_t kSplitGroup = 1024;  // the largest work-group of nn_gemm_splitk

}  // namespace

LinearPath linear_path() {
  const int o = path_override();
  if (o >= 0) return static_cast<LinearPath>(o);
  static const LinearPath env = path_from_env();
  return env;
}
void set_linear_path(LinearPath p) { path_override() = static_cast<int>(p); }
std::string linear_path_name(LinearPath p) {
  return p == LinearPath::Reference ? "reference" : p == LinearPath::Clblast ? "clblast" : "tiled";
}

WeightGradientKernel weight_gradient_kernel(const ocl::DeviceInfo& device) {
  if (const int o = wgrad_override(); o >= 0) return static_cast<WeightGradientKernel>(o);
  static const int env = wgrad_from_env();
  if (env >= 0) return static_cast<WeightGradientKernel>(env);
  return device.is_cpu() ? WeightGradientKernel::Chunked : WeightGradientKernel::Grouped;
}
void set_weight_gradient_kernel(int kernel) { wgrad_override() = kernel; }
std::string weight_gradient_kernel_name(WeightGradientKernel k) {
  return k == WeightGradientKernel::Chunked ? "chunked" : "grouped";
}

bool narrow_vector_cpu(const ocl::DeviceInfo& device) {
  return device.is_cpu() && device.native_vector_width_float > 0 && device.native_vector_width_float <= 8;
}

GemmTile choose_tile(size_t M, size_t N, size_t K, const ocl::DeviceInfo* device) {
  (void)K;
  if (const char* e = std::getenv("CTRLAVATAR_NN_TILE"); e && *e) {
    GemmTile t;
    if (std::sscanf(e, "%dx%d", &t.rm, &t.vn) != 2 || t.rm < 1 || t.rm > 16 || t.vn < 1 || t.vn > 4)
      throw ArgumentError(std::string("CTRLAVATAR_NN_TILE='") + e + "' (RMxVN, RM 1..16, VN 1..4)");
    return t;
  }
  // AVX2 (2-vCPU AMD EPYC, PoCL 3.1, docs/performance.md): 4 × 1 is 4 float16 accumulators in 8 of
  // the 16 ymm registers; f_delta's 256-wide forward went 1.47× faster than with 6 × 4 and the paper
  // preset's training step 1.23×; 2 × 2 came close, 8 × 1, 3 × 2 and 4 × 2 spill.
  if (device && narrow_vector_cpu(*device)) return {4, 1};
  // Measured on the AVX-512 CI device (docs/performance.md, ## nn): narrow outputs waste lanes of a
  // second vector, so they take one vector and more rows; 64 columns per tile from 64 on —
  // 4 × 64 (16 accumulators) up to 191 columns, 6 × 64 (24 accumulators, 4 B vectors and a
  // broadcast in 29 of the 32 zmm registers) from 192: each 10–30% over 8 × 32 where it is chosen.
  if (N < 32) return {8, 1};  // 17..31: one vector tile and a shifted one, not a gathered tail
  if (M < 8) return {4, 2};
  if (N < 64) return {8, 2};
  if (N < 192) return {4, 4};
  return {6, 4};
}

Gemm::Gemm(ocl::Context& ctx) : ctx_(ctx) {}

ocl::Kernel& Gemm::kernel(const std::string& name, GemmTile tile) {
  for (auto& [key, k] : kernels_)
    if (key.first == name && !(key.second < tile) && !(tile < key.second)) return *k;
  const std::string options =
      "-cl-denorms-are-zero -DNN_RM=" + std::to_string(tile.rm) + " -DNN_VN=" + std::to_string(tile.vn);
  const auto& prog = ctx_.program("nn_gemm.cl", options);
  kernels_.emplace_back(std::make_pair(name, tile), std::make_unique<ocl::Kernel>(prog, name));
  return *kernels_.back().second;
}

void Gemm::run(ocl::Context& ctx, const ocl::Buffer<float>& A, size_t a_off, size_t sam, size_t sak,
               const ocl::Buffer<float>& B, size_t b_off, ocl::Buffer<float>& C, size_t c_off, size_t M,
               size_t N, size_t K, const ocl::Buffer<float>* bias, size_t bias_off, size_t bias_rows,
               bool accumulate, ocl::Buffer<float>* Y, float softplus_beta, GemmTile tile, const char* what) {
  if (M * N == 0) return;
  if (tile.rm == 0) tile = choose_tile(M, N, K, &ctx.device());
  const size_t a_last = K == 0 ? 0 : (M - 1) * sam + (K - 1) * sak + 1;
  if (a_off + a_last > A.size() || b_off + K * N > B.size() || c_off + M * N > C.size() ||
      (bias && bias_rows > 0 && bias_off + N > bias->size()) || (Y && M * N > Y->size()))
    throw ArgumentError("nn_gemm: " + std::to_string(M) + "×" + std::to_string(N) + "×" + std::to_string(K) +
                        " is out of range for " + A.describe() + ", " + B.describe() + " or " + C.describe());
  if (Y && accumulate) throw ArgumentError("nn_gemm: a fused activation needs accumulate = false");
  const size_t tn = 16 * size_t(tile.vn);
  const size_t items = ceil_div(M, tile.rm) * ceil_div(N, tn);
  u32(items);
  u32(a_off + a_last);
  u32(c_off + M * N);
  const ocl::Buffer<float>& bb = bias ? *bias : B;  // a valid buffer, never read without bias
  ocl::Buffer<float>& yy = Y ? *Y : C;              // never written without the activation
  auto& k = kernel("nn_gemm", tile);
  k.set_args(A, u32(a_off), u32(sam), u32(sak), B, u32(b_off), C, u32(c_off), u32(M), u32(N), u32(K), bb,
             u32(bias_off), u32(bias ? bias_rows : 0), cl_int(accumulate ? 1 : 0), yy,
             cl_int(Y && softplus_beta > 0 ? 2 : 0), softplus_beta, B, u32(0), 1.0f, cl_int(0));
  profile::record(k.launch1d(ctx.queue(), items, kLocal), what, 2.0 * double(M) * double(N) * double(K),
                  4.0 * (double(M) * K + double(K) * N + double(M) * N * (1 + accumulate + (Y != nullptr))));
}

void Gemm::run_gated(ocl::Context& ctx, const ocl::Buffer<float>& A, size_t sam, size_t sak,
                     const ocl::Buffer<float>& B, size_t b_off, ocl::Buffer<float>& dz, size_t M, size_t N,
                     size_t K, const ocl::Buffer<float>& z, size_t ga, float beta, float gscale,
                     ocl::Buffer<float>* de, bool accumulate_de, GemmTile tile) {
  if (M * N == 0) return;
  if (tile.rm == 0) tile = choose_tile(M, N, K, &ctx.device());
  const size_t a_last = K == 0 ? 0 : (M - 1) * sam + (K - 1) * sak + 1;
  if (ga > N || (ga < N && !de) || a_last > A.size() || b_off + K * N > B.size() || M * ga > dz.size() ||
      M * ga > z.size() || (de && M * (N - ga) > de->size()))
    throw ArgumentError("nn_gemm (gated): " + std::to_string(M) + "×" + std::to_string(N) + "×" +
                        std::to_string(K) + " with " + std::to_string(ga) +
                        " gated columns is out of range for " + A.describe() + ", " + B.describe() + ", " +
                        dz.describe() + " or " + z.describe());
  const size_t items = ceil_div(M, tile.rm) * ceil_div(N, 16 * size_t(tile.vn));
  u32(items);
  u32(a_last);
  u32(M * N);
  ocl::Buffer<float>& dd = de ? *de : dz;  // never written when ga = N
  auto& k = kernel("nn_gemm", tile);
  k.set_args(A, u32(0), u32(sam), u32(sak), B, u32(b_off), dz, u32(0), u32(M), u32(N), u32(K), B, u32(0),
             u32(0), cl_int(0), dd, cl_int(3), beta, z, u32(ga), gscale, cl_int(accumulate_de ? 1 : 0));
  profile::record(k.launch1d(ctx.queue(), items, kLocal), "gemm input gradient + softplus backward",
                  2.0 * double(M) * double(N) * double(K),
                  4.0 * (double(M) * K + double(K) * N + double(M) * ga * 2 +
                         double(M) * (N - ga) * (1 + accumulate_de)));
}

std::pair<size_t, size_t> Gemm::split(size_t M, size_t N, size_t K, GemmTile t) {
  const size_t tiles = ceil_div(M, t.rm) * ceil_div(N, 16 * size_t(t.vn));
  const size_t groups = ceil_div(tiles, kSplitGroup);
  size_t chunks = std::min(ceil_div(K, 4096), std::max<size_t>(2, ceil_div(16, groups)));
  chunks = std::min(chunks, std::max<size_t>(1, (size_t(4) << 20) / (M * N)));
  chunks = std::max<size_t>(chunks, 1);
  const size_t len = ceil_div(K, chunks);
  return {ceil_div(K, len), len};
}

std::pair<size_t, size_t> Gemm::split_chunked(size_t M, size_t N, size_t K) {
  // 32 chunks of ≥ 1024 rows: enough work-items to balance a many-core CPU, few enough slabs
  // (≤ 4M floats) that the final reduction stays small.
  size_t chunks = std::clamp<size_t>(ceil_div(K, 1024), 1, 32);
  chunks = std::min(chunks, std::max<size_t>(1, (size_t(4) << 20) / (M * N)));
  const size_t len = ceil_div(K, chunks);
  return {ceil_div(K, len), len};
}

void Gemm::reduce(ocl::Context& ctx, size_t p_off, size_t chunks, size_t n, ocl::Buffer<float>& out,
                  size_t off, bool accumulate) {
  auto& k = kernel("nn_gemm_reduce", {1, 1});
  k.set_args(partial_, u32(p_off), u32(chunks), u32(n), out, u32(off), cl_int(accumulate ? 1 : 0));
  profile::record(k.launch1d(ctx.queue(), ceil_div(n, 8), kLocal), "split-K reduce", double(chunks) * n,
                  4.0 * double(n) * (chunks + 1 + accumulate));
}

void Gemm::run_splitk(ocl::Context& ctx, const ocl::Buffer<float>& A, size_t sam, size_t sak,
                      const ocl::Buffer<float>& B, ocl::Buffer<float>& out, size_t off, size_t M, size_t N,
                      size_t K, bool accumulate, GemmTile tile, ocl::Buffer<float>* bias_out, size_t bias_off,
                      size_t bias_rows) {
  if (M * N == 0) return;
  if (off + M * N > out.size())
    throw ArgumentError("nn_gemm_splitk: output out of range for " + out.describe());
  if (bias_out && bias_off + M > bias_out->size())
    throw ArgumentError("nn_gemm_splitk: bias gradient out of range for " + bias_out->describe());
  if (!bias_out || bias_rows > K) bias_rows = bias_out ? K : 0;
  if (K == 0) {
    if (!accumulate) out.fill(ctx.queue(), 0.0f, off, M * N);
    return;
  }
  if ((M - 1) * sam + (K - 1) * sak + 1 > A.size() || K * N > B.size())
    throw ArgumentError("nn_gemm_splitk: " + std::to_string(M) + "×" + std::to_string(N) + "×" +
                        std::to_string(K) + " is out of range for " + A.describe() + " or " + B.describe());
  if (tile.rm == 0) tile = choose_tile(M, N, K, &ctx.device());
  const bool chunked = weight_gradient_kernel(ctx.device()) == WeightGradientKernel::Chunked;
  const auto [chunks, len] = chunked ? split_chunked(M, N, K) : split(M, N, K, tile);
  if (partial_.size() < chunks * (M * N + M) || partial_.empty())
    partial_ = ocl::Buffer<float>(ctx, chunks * (M * N + M), "weight-gradient partial sums");
  u32((M - 1) * sam + (K - 1) * sak + 1);
  u32(K * N);
  const double flops = 2.0 * double(M) * double(N) * double(K),
               bytes = 4.0 * (double(M) * K + double(K) * N + double(chunks) * M * N);
  if (chunked) {
    // Blocks of rows that, with the slab, stay in L2 (measured best: 128 rows at 128 + 128
    // features, 64 at 256 + 256, 32 at 512 + 512).
    const size_t sub = std::clamp<size_t>((size_t(32) << 10) / (M + N), 16, 256);
    auto& k = kernel("nn_gemm_wgrad", tile);
    k.set_args(A, u32(0), u32(sam), u32(sak), B, u32(0), partial_, u32(M), u32(N), u32(K), u32(len), u32(sub),
               u32(bias_rows), u32(chunks));
    profile::record(k.launch(ctx.queue(), ocl::NDRange(chunks), ocl::NDRange(1)),
                    "gemm weight gradient (chunked)", flops, bytes);
  } else {
    const size_t tiles = ceil_div(M, tile.rm) * ceil_div(N, 16 * size_t(tile.vn));
    const size_t sub = std::clamp<size_t>((size_t(64) << 10) / (M + N), 16, 1024);
    auto& k = kernel("nn_gemm_splitk", tile);
    k.set_args(A, u32(0), u32(sam), u32(sak), B, u32(0), partial_, u32(M), u32(N), u32(K), u32(len), u32(sub),
               u32(bias_rows));
    // One work-group holds every tile (up to kSplitGroup): then each block of `sub` rows is read
    // from memory once per chunk and served from cache to all tiles. Narrower groups re-read the
    // whole chunk once per group (measured 3× slower at 512 × 512).
    // (Bounded by the device's largest work-group: GPUs often allow 256.)
    const size_t device_max = ctx.device().max_work_group_size;
    const size_t cap = device_max >= kLocal ? std::min(kSplitGroup, device_max / kLocal * kLocal)
                                            : std::max<size_t>(device_max, 1);
    const size_t local = std::min(ocl::round_up(tiles, kLocal), cap);
    profile::record(
        k.launch(ctx.queue(), ocl::NDRange(ocl::round_up(tiles, local), chunks), ocl::NDRange(local, 1)),
        "gemm weight gradient (split-K)", flops, bytes);
  }
  reduce(ctx, 0, chunks, M * N, out, off, accumulate);
  if (bias_rows > 0) reduce(ctx, chunks * M * N, chunks, M, *bias_out, bias_off, true);
}

void Gemm::column_sums(ocl::Context& ctx, const ocl::Buffer<float>& X, size_t rows, size_t N,
                       ocl::Buffer<float>& out, size_t off, bool accumulate) {
  if (N == 0) return;
  if (off + N > out.size() || rows * N > X.size())
    throw ArgumentError("nn_colsum: out of range for " + X.describe() + " or " + out.describe());
  const size_t chunks = std::clamp<size_t>(ceil_div(rows, 2048), 1, 64);
  const size_t len = rows == 0 ? 1 : ceil_div(rows, chunks);
  if (partial_.size() < chunks * N || partial_.empty())
    partial_ = ocl::Buffer<float>(ctx, std::max(chunks * N, partial_.size()), "weight-gradient partial sums");
  u32(rows * N);
  auto& k = kernel("nn_colsum_splitk", {1, 1});
  k.set_args(X, partial_, u32(rows), u32(N), u32(len), u32(chunks));
  profile::record(k.launch1d(ctx.queue(), chunks * N, kLocal), "bias gradient (column sums)",
                  double(rows) * N, 4.0 * double(rows) * N);
  reduce(ctx, 0, chunks, N, out, off, accumulate);
}

void Gemm::clblast(ocl::Context& ctx, bool trans_a, bool trans_b, size_t M, size_t N, size_t K,
                   const ocl::Buffer<float>& A, size_t a_off, size_t lda, const ocl::Buffer<float>& B,
                   size_t b_off, size_t ldb, ocl::Buffer<float>& C, size_t c_off, bool accumulate) {
  if (M * N == 0) return;
  cl_command_queue q = ctx.queue().get();
  cl_event event = nullptr;
  const auto status = clblast::Gemm<float>(
      clblast::Layout::kRowMajor, trans_a ? clblast::Transpose::kYes : clblast::Transpose::kNo,
      trans_b ? clblast::Transpose::kYes : clblast::Transpose::kNo, M, N, K, 1.0f, A.get(), a_off, lda,
      B.get(), b_off, ldb, accumulate ? 1.0f : 0.0f, C.get(), c_off, N, &q, &event);
  if (status != clblast::StatusCode::kSuccess)
    throw ocl::Error("CLBlast SGEMM " + std::to_string(M) + "×" + std::to_string(N) + "×" +
                     std::to_string(K) + " failed with status " + std::to_string(static_cast<int>(status)));
  profile::record(ocl::Event(event), "CLBlast SGEMM", 2.0 * double(M) * double(N) * double(K),
                  4.0 * (double(M) * K + double(K) * N + double(M) * N * (1 + accumulate)));
}

void Gemm::add_bias(ocl::Context& ctx, ocl::Buffer<float>& C, size_t c_off, size_t rows, size_t N,
                    const ocl::Buffer<float>& bias, size_t off) {
  if (rows * N == 0) return;
  u32(c_off + rows * N);
  auto& k = kernel("nn_add_bias", {1, 1});
  k.set_args(C, u32(c_off), u32(rows), u32(N), bias, u32(off));
  profile::record(k.launch1d(ctx.queue(), rows * N, kLocal), "bias (CLBlast path)", double(rows) * N,
                  8.0 * double(rows) * N);
}

}  // namespace ctrlavatar::nn
