#include "nn/jacobian.hpp"

#include "host/cl_error.hpp"

namespace ctrlavatar::nn {

void split_tangents(ocl::Context& ctx, const Tensor& t, Tensor& value, Tensor& jacobian) {
  if (t.slabs() < 2) throw ocl::Error("split_tangents: " + t.describe() + " has no tangent slabs");
  value.reshape(ctx, t.points(), t.features(), 1, "value");
  jacobian.reshape(ctx, t.points() * (t.slabs() - 1), t.features(), 1, "jacobian");
  auto& q = ctx.queue();
  value.buffer().copy_from(q, t.buffer(), t.slab_size(), 0, 0);
  jacobian.buffer().copy_from(q, t.buffer(), t.size() - t.slab_size(), t.slab_size(), 0);
}

void join_tangents(ocl::Context& ctx, const Tensor* d_value, const Tensor& d_jacobian, size_t points, Tensor& out) {
  if (points == 0 || d_jacobian.slabs() != 1 || d_jacobian.points() % points != 0)
    throw ocl::Error("join_tangents: " + d_jacobian.describe() + " is not a whole number of slabs of " +
                     std::to_string(points) + " points");
  const size_t F = d_jacobian.features(), slabs = 1 + d_jacobian.points() / points;
  if (d_value && (d_value->points() != points || d_value->features() != F || d_value->slabs() != 1))
    throw ocl::Error("join_tangents: " + d_value->describe() + " does not match " + d_jacobian.describe());
  out.reshape(ctx, points, F, slabs, "gradient with tangents");
  auto& q = ctx.queue();
  if (d_value) {
    out.buffer().copy_from(q, d_value->buffer(), points * F, 0, 0);
  } else {
    out.buffer().fill(q, 0.0f, 0, points * F);
  }
  out.buffer().copy_from(q, d_jacobian.buffer(), d_jacobian.size(), 0, points * F);
}

}  // namespace ctrlavatar::nn
