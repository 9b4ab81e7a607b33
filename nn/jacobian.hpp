#pragma once
// Using the tangent slabs of a forward-mode pass (tensor.hpp) as ordinary tensors: split a
// network output into its value and its Jacobian, and assemble the gradient of the whole from
// the gradients of the parts, so any loss (nn/loss.hpp) can act on a Jacobian, e.g. on the
// normals ∂occ/∂x of the occupancy network.
#include "host/ocl/kernel.hpp"
#include "nn/module.hpp"
#include "nn/tensor.hpp"

namespace ctrlavatar::nn {

// value = slab 0 (P × F); jacobian = slabs 1..S−1 as one slab of (S−1)·P rows × F, row
// (k−1)·P + p holding ∂value_p/∂x_{dim k}. Both are copies (queued).
void split_tangents(ocl::Context& ctx, const Tensor& t, Tensor& value, Tensor& jacobian);

// out (P × F, S slabs) = [d_value or 0, d_jacobian] (queued); d_jacobian has (S−1)·P rows.
void join_tangents(ocl::Context& ctx, const Tensor* d_value, const Tensor& d_jacobian, size_t points,
                   Tensor& out);

// A Jacobian of T slabs of P rows × F (as split_tangents gives it) as P rows of T·F: row p is
// [∂value_p/∂x_1, …, ∂value_p/∂x_T] (for an occupancy logit: the gradient ∇occ at point p).
// rows_to_slabs is the inverse (for gradients). Queued.
void slabs_to_rows(ocl::Context& ctx, const Tensor& jacobian, size_t points, Tensor& rows);
void rows_to_slabs(ocl::Context& ctx, const Tensor& rows, size_t slabs, Tensor& jacobian);

// y = x / max(‖x‖, eps) per row (PyTorch's F.normalize), e.g. normals from ∇occ. Value slabs only.
class L2Normalize : public Module {
 public:
  L2Normalize(ocl::Context& ctx, size_t features, float eps = 1e-12f);
  std::string kind() const override { return "l2_normalize"; }
  size_t input_features() const override { return features_; }
  size_t output_features() const override { return features_; }
  const Tensor& forward(ocl::Context& ctx, const Tensor& input) override;
  const Tensor& backward(ocl::Context& ctx, const Tensor& d_output) override;

 private:
  size_t features_;
  float eps_;
  const Tensor* input_ = nullptr;
  Tensor out_t_, d_in_;
  ocl::Kernel fwd_, bwd_;
};

}  // namespace ctrlavatar::nn
