#pragma once
// Adam over a ParameterStore (kernels/nn_adam.cl): bias-corrected, a learning rate per parameter
// group, optional global gradient-norm clipping (PyTorch's clip_grad_norm_: scale all gradients
// by min(1, max_norm/(‖g‖ + 1e−6))), the norm from the deterministic Reducer. A step queues a
// reduction and one launch per view; nothing is read back.
#include <cstdint>
#include <map>

#include "host/ocl/kernel.hpp"
#include "host/ocl/reduce.hpp"
#include "nn/parameters.hpp"

namespace ctrlavatar::nn {

struct AdamOptions {
  float lr = 1e-3f;
  float beta1 = 0.9f, beta2 = 0.999f, eps = 1e-8f;
  float clip_norm = 0.0f;  // 0: no clipping
};

class Adam {
 public:
  Adam(ocl::Context& ctx, ParameterStore& store, AdamOptions options = {});
  void set_group_lr(int group, float lr) { group_lr_[group] = lr; }
  float lr(int group) const;
  const AdamOptions& options() const { return options_; }

  void step(ocl::Context& ctx);
  std::uint64_t steps() const { return step_; }

  // The first and second moments (same layout as the parameters) and the step, for checkpoints.
  ocl::Buffer<float>& m() { return m_; }
  ocl::Buffer<float>& v() { return v_; }
  void set_steps(std::uint64_t s) { step_ = s; }
  // ‖g‖ of the last step, before clipping (blocking read).
  float last_grad_norm(ocl::Context& ctx);

 private:
  ParameterStore& store_;
  AdamOptions options_;
  std::map<int, float> group_lr_;
  std::uint64_t step_ = 0;
  ocl::Buffer<float> m_, v_, sumsq_;
  ocl::Reducer reducer_;
  ocl::Kernel kernel_;
};

}  // namespace ctrlavatar::nn
