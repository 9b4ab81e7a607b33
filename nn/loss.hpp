#pragma once
// Losses: BCE-with-logits, MSE, L1, each with an optional per-point mask and per-point weight
// (kernels/nn_loss.cl). loss = scale · Σ_{p,f} w_p·ℓ(z_pf, y_pf) with w_p = weight_p·[mask_p]
// and scale = 1/(P·F) for Reduction::Mean, 1/(F·Σ_p [mask_p]) for MaskedMean (the mean over the
// points the mask keeps; it reads the mask back, a blocking transfer), 1 for Sum; times `factor`.
// Sums are the deterministic Reducer's.
#include <cstdint>
#include <string>

#include "host/ocl/buffer.hpp"
#include "host/ocl/kernel.hpp"
#include "host/ocl/reduce.hpp"
#include "nn/tensor.hpp"

namespace ctrlavatar::nn {

enum class LossKind { BCEWithLogits = 0, MSE = 1, L1 = 2 };
enum class Reduction { Mean, MaskedMean, Sum };
LossKind loss_from_name(const std::string& name);  // "bce", "mse", "l1"

struct LossInputs {
  const Tensor* prediction = nullptr;               // P × F, one slab
  const Tensor* target = nullptr;                   // same shape
  const ocl::Buffer<float>* weight = nullptr;       // P values, optional
  const ocl::Buffer<std::uint8_t>* mask = nullptr;  // P values (0 drops the point), optional
};

class Loss {
 public:
  Loss(ocl::Context& ctx, LossKind kind, Reduction reduction = Reduction::Mean, float factor = 1.0f);
  // The loss value (blocking: it reads the sum back). Keeps the inputs for backward.
  float forward(ocl::Context& ctx, const LossInputs& in);
  // The same without waiting: the value lands in result[0] on the device (training loops that
  // do not log every step need no host round trip).
  void forward_into(ocl::Context& ctx, const LossInputs& in, ocl::Buffer<float>& result);
  // ∂loss/∂prediction (written, not accumulated), queued.
  const Tensor& backward(ocl::Context& ctx);
  LossKind kind() const { return kind_; }

 private:
  float scale(ocl::Context& ctx) const;
  void queue_terms(ocl::Context& ctx, const LossInputs& in);
  LossKind kind_;
  Reduction reduction_;
  float factor_;
  LossInputs in_;
  float scale_ = 1.0f;
  Tensor terms_, grad_;
  ocl::Buffer<float> dummy_f_;
  ocl::Buffer<std::uint8_t> dummy_m_;
  ocl::Reducer reducer_;
  ocl::Kernel fwd_, bwd_;
};

}  // namespace ctrlavatar::nn
