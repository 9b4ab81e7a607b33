#include "geometry/deform/lbs.hpp"

#include <algorithm>

#include "host/base/errors.hpp"
#include "host/ocl/kernel.hpp"

namespace ctrlavatar::geometry {

void to_affine12(const Eigen::Matrix4d& m, float* out) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) out[4 * r + c] = static_cast<float>(m(r, c));
}

Eigen::Matrix4d from_affine12(const float* a) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = a[4 * r + c];
  return m;
}

namespace {
void require(const ocl::Buffer<float>& b, size_t count, const char* what) {
  if (b.size() < count)
    throw ArgumentError(std::string("LBS: ") + what + " " + b.describe() + " is smaller than the " +
                        std::to_string(count) + " values needed");
}
}  // namespace

LinearBlendSkinning::LinearBlendSkinning(ocl::Context& ctx, LbsOptions options)
    : ctx_(ctx),
      program_(
          ctx.program("deform_lbs.cl", options.mutate_backward ? "-DCTRLAVATAR_MUTATE_BACKWARD=1" : "")) {}

ocl::Event LinearBlendSkinning::forward(const ocl::Buffer<float>& x, const ocl::Buffer<float>& weights,
                                        const ocl::Buffer<float>& transforms, size_t n, size_t joints,
                                        ocl::Buffer<float>& y) {
  require(x, 3 * n, "points");
  require(weights, n * joints, "weights");
  require(transforms, 12 * joints, "transforms");
  require(y, 3 * n, "output");
  ocl::Kernel k(program_, "lbs_forward");
  k.set_args(x, weights, transforms, cl_uint(n), cl_uint(joints), y);
  return k.launch1d(ctx_.queue(), n, 64);
}

ocl::Event LinearBlendSkinning::backward_points(const ocl::Buffer<float>& grad_y, const ocl::Buffer<float>& x,
                                                const ocl::Buffer<float>& weights,
                                                const ocl::Buffer<float>& transforms, size_t n, size_t joints,
                                                ocl::Buffer<float>& grad_x,
                                                ocl::Buffer<float>& grad_weights) {
  require(grad_y, 3 * n, "output gradient");
  require(grad_x, 3 * n, "point gradient");
  require(grad_weights, n * joints, "weight gradient");
  ocl::Kernel k(program_, "lbs_backward_points");
  k.set_args(grad_y, x, weights, transforms, cl_uint(n), cl_uint(joints), grad_x, grad_weights);
  return k.launch1d(ctx_.queue(), n, 64);
}

ocl::Event LinearBlendSkinning::backward_transforms(const ocl::Buffer<float>& grad_y,
                                                    const ocl::Buffer<float>& x,
                                                    const ocl::Buffer<float>& weights, size_t n,
                                                    size_t joints, ocl::Buffer<float>& grad_transforms) {
  require(grad_transforms, 12 * joints, "transform gradient");
  // The partition depends on n only: deterministic results on every device and thread count.
  const size_t chunks = std::clamp<size_t>((n + 511) / 512, 1, 256);
  const size_t chunk = (n + chunks - 1) / chunks;
  if (partial_.size() < chunks * joints * 12)
    partial_ = ocl::Buffer<float>(ctx_, chunks * joints * 12, "LBS transform-gradient partials");
  ocl::Kernel k(program_, "lbs_backward_transforms_partial");
  k.set_args(grad_y, x, weights, cl_uint(n), cl_uint(joints), cl_uint(std::max<size_t>(chunk, 1)),
             cl_uint(chunks), partial_);
  k.launch(ctx_.queue(), ocl::NDRange(chunks, joints));
  ocl::Kernel sum(program_, "sum_partials");
  sum.set_args(partial_, cl_uint(chunks), cl_uint(joints * 12), grad_transforms);
  return sum.launch1d(ctx_.queue(), joints * 12, 64);
}

}  // namespace ctrlavatar::geometry
