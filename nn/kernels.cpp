#include "nn/kernels.hpp"

#include <atomic>

#include "host/base/errors.hpp"
#include "nn/profile.hpp"

namespace ctrlavatar::nn {

namespace {
std::atomic<Mutation> g_mutation{Mutation::None};
}

void set_mutation(Mutation m) { g_mutation = m; }
Mutation mutation() { return g_mutation; }

// Denormals are flushed to zero: a trained Softplus(100) network produces gradients in the
// denormal range, and denormal arithmetic on CPUs is ~100× slower (measured: a backward pass of
// the 8×128 occupancy net went from 17 ms to 178 ms over 50 training steps without the flag).
const ocl::Program& program(ocl::Context& ctx, const std::string& file, const std::string& extra_options) {
  std::string options = "-cl-denorms-are-zero";
  if (!extra_options.empty()) options += " " + extra_options;
  if (mutation() == Mutation::SoftplusSecondDerivative && file == "nn_activation.cl")
    options += " -DNN_MUTATE_SOFTPLUS_SECOND=1";
  return ctx.program(file, options);
}

Abt::Abt(ocl::Context& ctx) : kernel(program(ctx, "nn_linear.cl"), "nn_abt") {}

void Abt::run(ocl::Context& ctx, const ocl::Buffer<float>& A, size_t a_off, const ocl::Buffer<float>& B,
              size_t b_off, ocl::Buffer<float>& C, size_t c_off, size_t M, size_t N, size_t K,
              const ocl::Buffer<float>* bias, size_t bias_off, size_t bias_rows, bool accumulate) {
  if (M * N == 0) return;
  if (a_off + M * K > A.size() || b_off + N * K > B.size() || c_off + M * N > C.size())
    throw ArgumentError("nn_abt: " + std::to_string(M) + "×" + std::to_string(N) + "×" + std::to_string(K) +
                        " is out of range for " + A.describe() + ", " + B.describe() + " or " + C.describe());
  u32(((M + 1) / 2) * ((N + 3) / 4));  // the kernel indexes tiles, rows and columns in 32 bits
  u32(M * N);
  const ocl::Buffer<float>& bb = bias ? *bias : B;  // a valid buffer that is never read
  kernel.set_args(A, u32(a_off), B, u32(b_off), C, u32(c_off), u32(M), u32(N), u32(K), bb, u32(bias_off),
                  u32(bias ? bias_rows : 0), cl_int(accumulate ? 1 : 0));
  profile::record(kernel.launch1d(ctx.queue(), ((M + 1) / 2) * ((N + 3) / 4), kLocal), "nn_abt (reference)",
                  2.0 * double(M) * double(N) * double(K),
                  4.0 * (double(M) * K + double(N) * K + double(M) * N));
}

Transpose::Transpose(ocl::Context& ctx) : kernel(program(ctx, "nn_linear.cl"), "nn_transpose") {}

void Transpose::run(ocl::Context& ctx, const ocl::Buffer<float>& src, size_t src_off, ocl::Buffer<float>& dst,
                    size_t rows, size_t cols) {
  if (rows * cols == 0) return;
  if (src_off + rows * cols > src.size() || rows * cols > dst.size())
    throw ArgumentError("nn_transpose of " + std::to_string(rows) + "×" + std::to_string(cols) +
                        " is out of range for " + src.describe() + " or " + dst.describe());
  u32(rows * cols);
  kernel.set_args(src, u32(src_off), dst, u32(rows), u32(cols));
  profile::record(kernel.launch1d(ctx.queue(), rows * cols, kLocal), "transpose", 0.0, 8.0 * rows * cols);
}

AddInPlace::AddInPlace(ocl::Context& ctx) : kernel(program(ctx, "nn_combine.cl"), "nn_add_inplace") {}

void AddInPlace::run(ocl::Context& ctx, ocl::Buffer<float>& y, const ocl::Buffer<float>& x, size_t n) {
  if (n == 0) return;
  kernel.set_args(y, x, u32(n));
  profile::record(kernel.launch1d(ctx.queue(), n, kLocal), "add (skip gradients)", double(n), 12.0 * n);
}

}  // namespace ctrlavatar::nn
