#pragma once
// The forward of a narrow MLP in one kernel (kernels/nn_mlp_fused.cl): 16 points per work-item
// through every layer in private memory, no activation written to global memory. For inference
// of the ≤ 128-wide reference networks (the skinning field, f_cond): the Broyden steps of the
// deformer and animation evaluate them many times on the same weights. Training keeps the
// layer-by-layer path (its backward needs every layer's z). Value only, one slab (no tangents).
//
// Supported (supports()): no encoding, no skip, hidden width ≤ 128, Softplus between layers,
// identity output, every layer ≥ 8 outputs, every layer with a bias. The weights are read from
// the MLP's parameter store at every forward (weight normalisation applied), so it follows
// training.
#include <string>

#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"
#include "host/ocl/kernel.hpp"
#include "nn/kernels.hpp"
#include "nn/mlp.hpp"
#include "nn/tensor.hpp"

namespace ctrlavatar::nn {

class FusedMlpForward {
 public:
  static constexpr size_t kMaxWidth = 128;  // NN_FUSED_WIDTH of the kernel
  // Whether `mlp` can run fused; if not and `why` is given, the reason.
  static bool supports(const Mlp& mlp, std::string* why = nullptr);

  FusedMlpForward(ocl::Context& ctx, Mlp& mlp);  // throws ArgumentError naming the reason if not supported

  // y = mlp(x) for x of one slab, P × input; the result (P × output) is owned by this object.
  const Tensor& forward(ocl::Context& ctx, const Tensor& x);

 private:
  Mlp& mlp_;
  ocl::Kernel kernel_;
  Transpose transpose_;
  ocl::Buffer<float> wt_, w_tmp_;
  ocl::Buffer<cl_uint> dims_, w_off_, b_off_;
  Tensor out_;
};

}  // namespace ctrlavatar::nn
