#include "nn/optimizer.hpp"

#include <cmath>

#include "nn/kernels.hpp"
#include "nn/profile.hpp"

namespace ctrlavatar::nn {

Adam::Adam(ocl::Context& ctx, ParameterStore& store, AdamOptions options)
    : store_(store),
      options_(options),
      m_(ctx, store.size(), "adam m"),
      v_(ctx, store.size(), "adam v"),
      sumsq_(ctx, 1, "gradient sum of squares"),
      reducer_(ctx),
      kernel_(program(ctx, "nn_adam.cl"), "nn_adam_step") {
  m_.fill(ctx.queue(), 0.0f);
  v_.fill(ctx.queue(), 0.0f);
  sumsq_.fill(ctx.queue(), 0.0f);
}

float Adam::lr(int group) const {
  const auto it = group_lr_.find(group);
  return it == group_lr_.end() ? options_.lr : it->second;
}

void Adam::step(ocl::Context& ctx) {
  ++step_;
  const double t = double(step_);
  const float bc1 = float(1.0 - std::pow(double(options_.beta1), t));
  const float bc2 = float(1.0 - std::pow(double(options_.beta2), t));
  profile::record(reducer_.reduce_into(store_.grads(), ocl::ReduceOp::SumOfSquares, sumsq_),
                  "adam (gradient norm)", 2.0 * store_.size(), 4.0 * store_.size());
  for (const auto& view : store_.views()) {
    kernel_.set_args(store_.params(), store_.grads(), m_, v_, sumsq_, u32(view.offset), u32(view.count),
                     lr(view.group), options_.beta1, options_.beta2, options_.eps, bc1, bc2,
                     options_.clip_norm);
    profile::record(kernel_.launch1d(ctx.queue(), view.count, kLocal), "adam step", 10.0 * view.count,
                    28.0 * view.count);
  }
}

float Adam::last_grad_norm(ocl::Context& ctx) {
  float s = 0;
  sumsq_.download(ctx.queue(), &s, 1, 0);
  return std::sqrt(s);
}

}  // namespace ctrlavatar::nn
