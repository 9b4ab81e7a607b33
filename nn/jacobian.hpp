#pragma once
// Using the tangent slabs of a forward-mode pass (tensor.hpp) as ordinary tensors: split a
// network output into its value and its Jacobian, and assemble the gradient of the whole from
// the gradients of the parts, so any loss (nn/loss.hpp) can act on a Jacobian, e.g. on the
// normals ∂occ/∂x of the occupancy network.
#include "nn/tensor.hpp"

namespace ctrlavatar::nn {

// value = slab 0 (P × F); jacobian = slabs 1..S−1 as one slab of (S−1)·P rows × F, row
// (k−1)·P + p holding ∂value_p/∂x_{dim k}. Both are copies (queued).
void split_tangents(ocl::Context& ctx, const Tensor& t, Tensor& value, Tensor& jacobian);

// out (P × F, S slabs) = [d_value or 0, d_jacobian] (queued); d_jacobian has (S−1)·P rows.
void join_tangents(ocl::Context& ctx, const Tensor* d_value, const Tensor& d_jacobian, size_t points, Tensor& out);

}  // namespace ctrlavatar::nn
