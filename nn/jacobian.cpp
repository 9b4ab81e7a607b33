#include "nn/jacobian.hpp"

#include "host/base/errors.hpp"
#include "host/ocl/cl_error.hpp"
#include "nn/kernels.hpp"

namespace ctrlavatar::nn {

void split_tangents(ocl::Context& ctx, const Tensor& t, Tensor& value, Tensor& jacobian) {
  if (t.slabs() < 2) throw ArgumentError("split_tangents: " + t.describe() + " has no tangent slabs");
  value.reshape(ctx, t.points(), t.features(), 1, "value");
  jacobian.reshape(ctx, t.points() * (t.slabs() - 1), t.features(), 1, "jacobian");
  auto& q = ctx.queue();
  value.buffer().copy_from(q, t.buffer(), t.slab_size(), 0, 0);
  jacobian.buffer().copy_from(q, t.buffer(), t.size() - t.slab_size(), t.slab_size(), 0);
}

void join_tangents(ocl::Context& ctx, const Tensor* d_value, const Tensor& d_jacobian, size_t points,
                   Tensor& out) {
  if (points == 0 || d_jacobian.slabs() != 1 || d_jacobian.points() % points != 0)
    throw ArgumentError("join_tangents: " + d_jacobian.describe() + " is not a whole number of slabs of " +
                        std::to_string(points) + " points");
  const size_t F = d_jacobian.features(), slabs = 1 + d_jacobian.points() / points;
  if (d_value && (d_value->points() != points || d_value->features() != F || d_value->slabs() != 1))
    throw ArgumentError("join_tangents: " + d_value->describe() + " does not match " + d_jacobian.describe());
  out.reshape(ctx, points, F, slabs, "gradient with tangents");
  auto& q = ctx.queue();
  if (d_value) {
    out.buffer().copy_from(q, d_value->buffer(), points * F, 0, 0);
  } else {
    out.buffer().fill(q, 0.0f, 0, points * F);
  }
  out.buffer().copy_from(q, d_jacobian.buffer(), d_jacobian.size(), 0, points * F);
}

namespace {
void permute(ocl::Context& ctx, const Tensor& in, Tensor& out, size_t P, size_t T, size_t F, bool to_rows) {
  ocl::Kernel k(program(ctx, "nn_combine.cl"), "nn_slabs_rows");
  k.set_args(in.buffer(), out.buffer(), u32(P), u32(T), u32(F), cl_int(to_rows ? 1 : 0));
  k.launch1d(ctx.queue(), P * T * F, kLocal);
}
}  // namespace

void slabs_to_rows(ocl::Context& ctx, const Tensor& jacobian, size_t points, Tensor& rows) {
  if (points == 0 || jacobian.slabs() != 1 || jacobian.points() % points != 0)
    throw ArgumentError("slabs_to_rows: " + jacobian.describe() + " is not a whole number of slabs of " +
                        std::to_string(points) + " points");
  const size_t T = jacobian.points() / points, F = jacobian.features();
  rows.reshape(ctx, points, T * F, 1, "jacobian rows");
  permute(ctx, jacobian, rows, points, T, F, true);
}

void rows_to_slabs(ocl::Context& ctx, const Tensor& rows, size_t slabs, Tensor& jacobian) {
  if (slabs == 0 || rows.slabs() != 1 || rows.features() % slabs != 0)
    throw ArgumentError("rows_to_slabs: " + rows.describe() + " does not split into " +
                        std::to_string(slabs) + " slabs");
  const size_t P = rows.points(), F = rows.features() / slabs;
  jacobian.reshape(ctx, P * slabs, F, 1, "jacobian");
  permute(ctx, rows, jacobian, P, slabs, F, false);
}

L2Normalize::L2Normalize(ocl::Context& ctx, size_t features, float eps)
    : features_(features),
      eps_(eps),
      fwd_(program(ctx, "nn_combine.cl"), "nn_normalize_forward"),
      bwd_(program(ctx, "nn_combine.cl"), "nn_normalize_backward") {}

const Tensor& L2Normalize::forward(ocl::Context& ctx, const Tensor& x) {
  if (x.features() != features_ || x.slabs() != 1)
    throw ArgumentError("l2_normalize: " + x.describe() + " must have " + std::to_string(features_) +
                        " features and no tangents");
  input_ = &x;
  out_t_.reshape(ctx, x.points(), features_, 1, "normalized");
  fwd_.set_args(x.buffer(), out_t_.buffer(), u32(x.points()), u32(features_), eps_);
  fwd_.launch1d(ctx.queue(), x.points(), kLocal);
  return out_t_;
}

const Tensor& L2Normalize::backward(ocl::Context& ctx, const Tensor& dy) {
  if (!input_) throw ArgumentError("l2_normalize: backward before forward");
  if (dy.points() != input_->points() || dy.features() != features_ || dy.slabs() != 1)
    throw ArgumentError("l2_normalize backward: " + dy.describe() + " does not match the forward");
  d_in_.reshape(ctx, dy.points(), features_, 1, "normalize input gradient");
  bwd_.set_args(input_->buffer(), dy.buffer(), d_in_.buffer(), u32(dy.points()), u32(features_), eps_);
  bwd_.launch1d(ctx.queue(), dy.points(), kLocal);
  return d_in_;
}

}  // namespace ctrlavatar::nn
