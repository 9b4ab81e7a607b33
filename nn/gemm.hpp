#pragma once
// The fast path of nn/'s linear layers (kernels/nn_gemm.cl): a register-blocked GEMM with float16
// vectors along one contiguous operand row, a cache-blocked split-K weight gradient reduced
// deterministically (no atomics: the same bits every run), column sums for the bias gradient, and
// the choice of path.
//
// Paths: Tiled (this file), Reference (nn_abt + transposes, nn/kernels.hpp) or Clblast (CLBlast's
// untuned SGEMM per product, the same bias, weight-norm and column-sum kernels; a peer for the
// benchmark). The default is Tiled, measured fastest on every reference shape of the CI device
// (docs/performance.md); CTRLAVATAR_NN_PATH=reference|tiled|clblast forces one (read once), and
// set_linear_path overrides both (tests compare the paths in one process). Modules read the path
// at every call, so a switch applies to the next forward/backward.
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"
#include "host/ocl/kernel.hpp"

namespace ctrlavatar::nn {

enum class LinearPath { Reference, Tiled, Clblast };
LinearPath linear_path();
void set_linear_path(LinearPath p);
std::string linear_path_name(LinearPath p);

// The weight-gradient kernel of run_splitk: Grouped (nn_gemm_splitk: every tile in one work-group,
// blocks of rows shared between barriers; many work-items, for GPUs) or Chunked (nn_gemm_wgrad:
// one work-item per chunk walking all tiles; for CPUs, where it measured 1.05–1.29× faster). The
// default follows the device type; CTRLAVATAR_NN_WGRAD=grouped|chunked forces one (read once) and
// set_weight_gradient_kernel overrides both (tests run both). -1 clears the override.
enum class WeightGradientKernel { Grouped, Chunked };
WeightGradientKernel weight_gradient_kernel(const ocl::DeviceInfo& device);
void set_weight_gradient_kernel(int kernel);
std::string weight_gradient_kernel_name(WeightGradientKernel k);

// A register tile: RM rows × 16·VN columns of C per work-item.
struct GemmTile {
  int rm = 8, vn = 2;
  bool operator<(const GemmTile& o) const { return rm != o.rm ? rm < o.rm : vn < o.vn; }
};
// The tile for an M×N×K product on `device` (choice tables measured on the CI machines,
// docs/performance.md): the AVX-512 table for 32 vector registers, and for a CPU whose native
// float vector is at most 8 wide (AVX2: 16 registers of 8 floats, so one float16 accumulator takes
// two) RM × VN = 4 × 1 on every shape — the wider tiles spill there. Without a device: the AVX-512
// table (GPUs take it too until they have their own). CTRLAVATAR_NN_TILE=RMxVN (e.g. 8x2) forces
// one for every shape.
GemmTile choose_tile(size_t M, size_t N, size_t K, const ocl::DeviceInfo* device = nullptr);
// Whether `device` takes the AVX2 table above.
bool narrow_vector_cpu(const ocl::DeviceInfo& device);

class Gemm {
 public:
  explicit Gemm(ocl::Context& ctx);

  // C[c_off + m·N + n] = (accumulate ? C : 0) + Σ_k A[a_off + m·sam + k·sak]·B[b_off + k·N + n]
  //                      + (m < bias_rows ? bias[bias_off + n] : 0);
  // with softplus_beta > 0 (and not accumulate) also Y[m·N + n] = Softplus_β(C[m, n]).
  // `what` names the launch in the per-kernel profile (nn/profile.hpp).
  void run(ocl::Context& ctx, const ocl::Buffer<float>& A, size_t a_off, size_t sam, size_t sak,
           const ocl::Buffer<float>& B, size_t b_off, ocl::Buffer<float>& C, size_t c_off, size_t M, size_t N,
           size_t K, const ocl::Buffer<float>* bias, size_t bias_off, size_t bias_rows, bool accumulate,
           ocl::Buffer<float>* Y = nullptr, float softplus_beta = 0.0f, GemmTile tile = {0, 0},
           const char* what = "gemm");

  // The input gradient of a layer whose input is gscale·[Softplus_β(z), e] (e: ga ≤ N columns
  // wide z, the rest the skip's encoded input; ga = N without a skip), one slab, in one pass:
  //   g[m, n] = gscale·Σ_k dy[m·sam + k·sak]·B[k·N + n]
  //   dz[m·ga + n] = σ(β·z[m·ga + n])·g[m, n]          (n < ga)
  //   de[m·(N−ga) + n − ga] = (accumulate ? de : 0) + g[m, n]   (n ≥ ga)
  void run_gated(ocl::Context& ctx, const ocl::Buffer<float>& A, size_t sam, size_t sak,
                 const ocl::Buffer<float>& B, size_t b_off, ocl::Buffer<float>& dz, size_t M, size_t N,
                 size_t K, const ocl::Buffer<float>& z, size_t ga, float beta, float gscale,
                 ocl::Buffer<float>* de, bool accumulate_de, GemmTile tile = {0, 0});

  // out[off + m·N + n] = (accumulate ? out : 0) + Σ_{k<K} A[m·sam + k·sak]·B[k·N + n], split over k
  // in fixed chunks (a function of M, N and K only) and summed in ascending chunk order. With
  // bias_out, also bias_out[bias_off + m] += Σ_{k < bias_rows} A[m·sam + k·sak] (the bias
  // gradient, in the same pass over A), split and summed alike.
  void run_splitk(ocl::Context& ctx, const ocl::Buffer<float>& A, size_t sam, size_t sak,
                  const ocl::Buffer<float>& B, ocl::Buffer<float>& out, size_t off, size_t M, size_t N,
                  size_t K, bool accumulate, GemmTile tile = {0, 0}, ocl::Buffer<float>* bias_out = nullptr,
                  size_t bias_off = 0, size_t bias_rows = 0);

  // out[off + n] = (accumulate ? out : 0) + Σ_{r<rows} X[r·N + n], split and summed alike.
  void column_sums(ocl::Context& ctx, const ocl::Buffer<float>& X, size_t rows, size_t N,
                   ocl::Buffer<float>& out, size_t off, bool accumulate);

  // The same products through CLBlast (row-major SGEMM): C = (accumulate ? C : 0) + op(A)·op(B),
  // op(X) = Xᵀ where the flag says so; A is M×K after op, B is K×N after op.
  static void clblast(ocl::Context& ctx, bool trans_a, bool trans_b, size_t M, size_t N, size_t K,
                      const ocl::Buffer<float>& A, size_t a_off, size_t lda, const ocl::Buffer<float>& B,
                      size_t b_off, size_t ldb, ocl::Buffer<float>& C, size_t c_off, bool accumulate);
  // C[c_off + m·N + n] += bias[off + n] for m < rows.
  void add_bias(ocl::Context& ctx, ocl::Buffer<float>& C, size_t c_off, size_t rows, size_t N,
                const ocl::Buffer<float>& bias, size_t off);

  // How run_splitk splits K (chunks, rows per chunk), per kernel: a function of the shape only,
  // so the bits do not depend on the device's thread count.
  static std::pair<size_t, size_t> split(size_t M, size_t N, size_t K, GemmTile tile);
  static std::pair<size_t, size_t> split_chunked(size_t M, size_t N, size_t K);

 private:
  ocl::Kernel& kernel(const std::string& name, GemmTile tile);
  void reduce(ocl::Context& ctx, size_t p_off, size_t chunks, size_t n, ocl::Buffer<float>& out, size_t off,
              bool accumulate);
  ocl::Context& ctx_;
  std::vector<std::pair<std::pair<std::string, GemmTile>, std::unique_ptr<ocl::Kernel>>> kernels_;
  ocl::Buffer<float> partial_;
};

}  // namespace ctrlavatar::nn
