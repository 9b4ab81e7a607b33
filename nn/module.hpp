#pragma once
// The one contract of everything differentiable in nn/ (in the spirit of tiny-cuda-nn).
//
//   const Tensor& forward(ctx, input)    computes the output and keeps what backward needs (the
//                                        input tensor is referenced, not copied: keep it alive
//                                        and unchanged until backward);
//   const Tensor& backward(ctx, d_out)   ADDS the parameter gradients into the model's flat
//                                        gradient buffer (ParameterStore::grads) and returns the
//                                        gradient with respect to the input.
// Both are queued on ctx.queue() without waiting. Tensors may carry tangent slabs (tensor.hpp):
// then backward is the reverse mode of the combined value + tangent computation, so a loss on
// a Jacobian reaches the parameters (second derivatives of the activations included).
// Returned tensors are owned by the module and overwritten by its next call.
#include <string>

#include "host/ocl/context.hpp"
#include "nn/tensor.hpp"

namespace ctrlavatar::nn {

class Module {
 public:
  virtual ~Module() = default;
  virtual std::string kind() const = 0;
  virtual size_t input_features() const = 0;
  virtual size_t output_features() const = 0;
  virtual const Tensor& forward(ocl::Context& ctx, const Tensor& input) = 0;
  virtual const Tensor& backward(ocl::Context& ctx, const Tensor& d_output) = 0;
};

// The same contract for operations of two inputs (concatenation, Hadamard product).
class BinaryModule {
 public:
  virtual ~BinaryModule() = default;
  virtual std::string kind() const = 0;
  virtual const Tensor& forward(ocl::Context& ctx, const Tensor& a, const Tensor& b) = 0;
  // Gradients to both inputs: d_a() and d_b() afterwards.
  virtual void backward(ocl::Context& ctx, const Tensor& d_output) = 0;
  virtual const Tensor& d_a() const = 0;
  virtual const Tensor& d_b() const = 0;
};

}  // namespace ctrlavatar::nn
