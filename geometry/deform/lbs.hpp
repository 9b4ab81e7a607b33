#pragma once
// Linear blend skinning on the device (kernels/deform_lbs.cl), forward and backward.
//   forward:  y_i = (sum_j w_ij T_j) [x_i; 1]
//   backward: dL/dx, dL/dw per point; dL/dT per joint (a deterministic reduction over points)
// Points are n x 3 floats, weights n x J (dense), transforms J x 12 (3x4 row-major affine).
#include <Eigen/Core>

#include <vector>

#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"

namespace ctrlavatar::geometry {

// 3x4 row-major affine (12 floats) from a 4x4 matrix, and back.
void to_affine12(const Eigen::Matrix4d& m, float* out);
Eigen::Matrix4d from_affine12(const float* a);

struct LbsOptions {
  bool mutate_backward = false;  // test-only: builds a deliberately wrong backward
};

class LinearBlendSkinning {
 public:
  explicit LinearBlendSkinning(ocl::Context& ctx, LbsOptions options = {});

  ocl::Event forward(const ocl::Buffer<float>& x, const ocl::Buffer<float>& weights,
                     const ocl::Buffer<float>& transforms, size_t n, size_t joints, ocl::Buffer<float>& y);
  // grad_x (n x 3) and grad_weights (n x J) from grad_y.
  ocl::Event backward_points(const ocl::Buffer<float>& grad_y, const ocl::Buffer<float>& x,
                             const ocl::Buffer<float>& weights, const ocl::Buffer<float>& transforms,
                             size_t n, size_t joints, ocl::Buffer<float>& grad_x,
                             ocl::Buffer<float>& grad_weights);
  // grad_transforms (J x 12) from grad_y.
  ocl::Event backward_transforms(const ocl::Buffer<float>& grad_y, const ocl::Buffer<float>& x,
                                 const ocl::Buffer<float>& weights, size_t n, size_t joints,
                                 ocl::Buffer<float>& grad_transforms);

 private:
  ocl::Context& ctx_;
  const ocl::Program& program_;
  ocl::Buffer<float> partial_;
};

}  // namespace ctrlavatar::geometry
