#pragma once
// How nn/ gets its programs and launches its shared kernels, and the test-only mutation switch.
#include <string>

#include "host/base/errors.hpp"
#include "host/ocl/context.hpp"
#include "host/ocl/kernel.hpp"
#include "nn/tensor.hpp"

namespace ctrlavatar::nn {

// Test-only: deliberately wrong backward passes, to prove that the gradient checks can fail.
// Set before constructing the modules (kernel mutations are build defines of their programs).
enum class Mutation {
  None,
  LinearWeightGradDropsLastPoint,  // host: the weight-gradient reduction skips the last row
  SoftplusSecondDerivative,        // kernel: f'' of Softplus(β) loses its factor β
};
void set_mutation(Mutation m);
Mutation mutation();

// The program of kernels/<file> with the options nn/ uses (mutation defines included).
// `extra_options` (e.g. -DNAME=VALUE) are added to the build options and key the program cache.
const ocl::Program& program(ocl::Context& ctx, const std::string& file,
                            const std::string& extra_options = "");

// C = A·Bᵀ (+ bias) (+ C) on the device (kernels/nn_linear.cl, nn_abt).
struct Abt {
  explicit Abt(ocl::Context& ctx);
  // C[c_off + m·N + n] = (accumulate ? C : 0) + Σ_k A[a_off + m·K + k]·B[b_off + n·K + k]
  //                      + (m < bias_rows ? bias[bias_off + n] : 0)
  void run(ocl::Context& ctx, const ocl::Buffer<float>& A, size_t a_off, const ocl::Buffer<float>& B,
           size_t b_off, ocl::Buffer<float>& C, size_t c_off, size_t M, size_t N, size_t K,
           const ocl::Buffer<float>* bias, size_t bias_off, size_t bias_rows, bool accumulate);
  ocl::Kernel kernel;
};

struct Transpose {
  explicit Transpose(ocl::Context& ctx);
  // dst[c·rows + r] = src[src_off + r·cols + c]
  void run(ocl::Context& ctx, const ocl::Buffer<float>& src, size_t src_off, ocl::Buffer<float>& dst,
           size_t rows, size_t cols);
  ocl::Kernel kernel;
};

// y += x over n elements (kernels/nn_combine.cl).
struct AddInPlace {
  explicit AddInPlace(ocl::Context& ctx);
  void run(ocl::Context& ctx, ocl::Buffer<float>& y, const ocl::Buffer<float>& x, size_t n);
  ocl::Kernel kernel;
};

// Fills the ordinary 1-D launch contract: n items, the local size every nn kernel uses.
constexpr size_t kLocal = 64;

inline cl_uint u32(size_t v) {
  if (v > 0xffffffffull) throw ArgumentError("nn: size " + std::to_string(v) + " does not fit 32 bits");
  return static_cast<cl_uint>(v);
}

}  // namespace ctrlavatar::nn
