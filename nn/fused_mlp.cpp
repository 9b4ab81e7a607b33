#include "nn/fused_mlp.hpp"

#include <vector>

#include "host/base/errors.hpp"
#include "host/ocl/cl_error.hpp"
#include "nn/gemm.hpp"
#include "nn/profile.hpp"

namespace ctrlavatar::nn {

bool FusedMlpForward::supports(const Mlp& mlp, std::string* why) {
  const auto& c = mlp.config();
  auto no = [&](const std::string& reason) {
    if (why) *why = reason;
    return false;
  };
  if (c.frequencies > 0) return no("it has a frequency encoding");
  if (!c.skip.empty()) return no("it has a skip connection");
  if (c.hidden > kMaxWidth || c.input > kMaxWidth || c.output > kMaxWidth)
    return no("a layer is wider than " + std::to_string(kMaxWidth));
  if (c.activation != ActivationKind::Softplus) return no("its hidden activation is not Softplus");
  if (c.output_activation != ActivationKind::Identity) return no("its output activation is not the identity");
  for (const auto& l : mlp.linears()) {
    if (l->output_features() < 8) return no("layer '" + l->name() + "' has fewer than 8 outputs");
    if (!l->has_bias()) return no("layer '" + l->name() + "' has no bias");
  }
  return true;
}

namespace {
const Mlp& checked(const Mlp& mlp) {
  std::string why;
  if (!FusedMlpForward::supports(mlp, &why))
    throw ArgumentError("fused MLP forward: not for this network: " + why);
  return mlp;
}
}  // namespace

FusedMlpForward::FusedMlpForward(ocl::Context& ctx, Mlp& mlp)
    : mlp_((checked(mlp), mlp)),
      kernel_(program(ctx, "nn_mlp_fused.cl", narrow_vector_cpu(ctx.device()) ? "-DNN_FUSED_BLOCK=4" : ""),
              "nn_mlp_fused_forward"),
      transpose_(ctx) {
  std::vector<cl_uint> dims{cl_uint(mlp.config().input)}, w_off, b_off;
  size_t total = 0, widest = 0;
  for (const auto& l : mlp.linears()) {
    w_off.push_back(u32(total));
    b_off.push_back(u32(l->bias_offset()));
    dims.push_back(u32(l->output_features()));
    total += l->input_features() * l->output_features();
    widest = std::max(widest, l->input_features() * l->output_features());
  }
  wt_ = ocl::Buffer<float>(ctx, total, "fused MLP Wᵀ");
  w_tmp_ = ocl::Buffer<float>(ctx, widest, "fused MLP Wᵀ (one layer)");
  dims_ = ocl::Buffer<cl_uint>(ctx, dims, "fused MLP widths");
  w_off_ = ocl::Buffer<cl_uint>(ctx, w_off, "fused MLP weight offsets");
  b_off_ = ocl::Buffer<cl_uint>(ctx, b_off, "fused MLP bias offsets");
}

const Tensor& FusedMlpForward::forward(ocl::Context& ctx, const Tensor& x) {
  const auto& c = mlp_.config();
  if (x.features() != c.input || x.slabs() != 1)
    throw ArgumentError("fused MLP forward: needs one slab of " + std::to_string(c.input) +
                        " features, got " + x.describe());
  // Wᵀ of every layer, packed (in × out each), from the current parameters.
  size_t off = 0;
  for (const auto& l : mlp_.linears()) {
    const size_t in = l->input_features(), out = l->output_features();
    const auto [W, w_off] = l->effective_weights(ctx);
    transpose_.run(ctx, *W, w_off, w_tmp_, out, in);
    wt_.copy_from(ctx.queue(), w_tmp_, in * out, 0, off);
    off += in * out;
  }
  const size_t P = x.points();
  out_.reshape(ctx, P, c.output, 1, "fused MLP output");
  if (P == 0) return out_;
  u32(P * std::max(c.input, c.output));
  kernel_.set_args(x.buffer(), u32(P), u32(c.input), wt_, mlp_.store().params(), dims_, w_off_, b_off_,
                   u32(mlp_.linears().size()), c.beta, out_.buffer());
  double flops = 0;
  for (const auto& l : mlp_.linears()) flops += 2.0 * double(P) * l->input_features() * l->output_features();
  profile::record(kernel_.launch1d(ctx.queue(), (P + 15) / 16, 8), "fused MLP forward", flops,
                  4.0 * double(P) * (c.input + c.output));
  return out_;
}

}  // namespace ctrlavatar::nn
