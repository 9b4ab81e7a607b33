#include "nn/loss.hpp"

#include <numeric>

#include "host/base/errors.hpp"
#include "host/ocl/cl_error.hpp"
#include "nn/kernels.hpp"

namespace ctrlavatar::nn {

LossKind loss_from_name(const std::string& name) {
  if (name == "bce" || name == "bce_with_logits") return LossKind::BCEWithLogits;
  if (name == "mse") return LossKind::MSE;
  if (name == "l1") return LossKind::L1;
  throw ArgumentError("unknown loss '" + name + "' (bce, mse, l1)");
}

Loss::Loss(ocl::Context& ctx, LossKind kind, Reduction reduction, float factor)
    : kind_(kind),
      reduction_(reduction),
      factor_(factor),
      dummy_f_(ctx, 1, "no weight"),
      dummy_m_(ctx, 1, "no mask"),
      reducer_(ctx),
      fwd_(program(ctx, "nn_loss.cl"), "nn_loss_forward"),
      bwd_(program(ctx, "nn_loss.cl"), "nn_loss_backward") {
  dummy_f_.fill(ctx.queue(), 1.0f);
  dummy_m_.fill(ctx.queue(), std::uint8_t(1));
}

float Loss::scale(ocl::Context& ctx) const {
  const double PF = double(in_.prediction->points()) * double(in_.prediction->features());
  double s = 1.0;
  if (reduction_ == Reduction::Mean) {
    s = 1.0 / PF;
  } else if (reduction_ == Reduction::MaskedMean) {
    double kept = double(in_.prediction->points());
    if (in_.mask) {
      const auto m = in_.mask->download(ctx.queue());
      kept = 0;
      for (size_t p = 0; p < in_.prediction->points(); ++p) kept += m[p] != 0;
    }
    s = kept > 0 ? 1.0 / (kept * double(in_.prediction->features())) : 0.0;
  }
  return static_cast<float>(s * factor_);
}

void Loss::queue_terms(ocl::Context& ctx, const LossInputs& in) {
  if (!in.prediction || !in.target) throw ArgumentError("loss: prediction and target are required");
  const Tensor& z = *in.prediction;
  const Tensor& y = *in.target;
  if (z.slabs() != 1 || y.slabs() != 1 || z.points() != y.points() || z.features() != y.features())
    throw ArgumentError("loss: prediction " + z.describe() + " and target " + y.describe() +
                        " differ in shape");
  const size_t P = z.points();
  if (in.weight && in.weight->size() < P)
    throw ArgumentError("loss: weight " + in.weight->describe() + " has fewer than " + std::to_string(P) +
                        " points");
  if (in.mask && in.mask->size() < P)
    throw ArgumentError("loss: mask " + in.mask->describe() + " has fewer than " + std::to_string(P) +
                        " points");
  in_ = in;
  scale_ = scale(ctx);
  terms_.reshape(ctx, P, z.features(), 1, "loss terms");
  fwd_.set_args(z.buffer(), y.buffer(), in.weight ? *in.weight : dummy_f_, in.mask ? *in.mask : dummy_m_,
                terms_.buffer(), u32(P), u32(z.features()), cl_int(kind_), cl_int(in.weight ? 1 : 0),
                cl_int(in.mask ? 1 : 0), scale_);
  fwd_.launch1d(ctx.queue(), z.size(), kLocal);
}

float Loss::forward(ocl::Context& ctx, const LossInputs& in) {
  queue_terms(ctx, in);
  return reducer_.reduce(terms_.buffer(), ocl::ReduceOp::Sum, terms_.size());
}

void Loss::forward_into(ocl::Context& ctx, const LossInputs& in, ocl::Buffer<float>& result) {
  queue_terms(ctx, in);
  reducer_.reduce_into(terms_.buffer(), ocl::ReduceOp::Sum, result, terms_.size());
}

const Tensor& Loss::backward(ocl::Context& ctx) {
  if (!in_.prediction) throw ArgumentError("loss: backward before forward");
  const Tensor& z = *in_.prediction;
  grad_.reshape(ctx, z.points(), z.features(), 1, "loss gradient");
  bwd_.set_args(z.buffer(), in_.target->buffer(), in_.weight ? *in_.weight : dummy_f_,
                in_.mask ? *in_.mask : dummy_m_, grad_.buffer(), u32(z.points()), u32(z.features()),
                cl_int(kind_), cl_int(in_.weight ? 1 : 0), cl_int(in_.mask ? 1 : 0), scale_);
  bwd_.launch1d(ctx.queue(), z.size(), kLocal);
  return grad_;
}

}  // namespace ctrlavatar::nn
