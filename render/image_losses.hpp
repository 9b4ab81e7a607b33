#pragma once
// The texture stage's image losses on the device (kernels/render_image_loss.cl): L1 and SSIM
// (the reference's: 11×11 Gaussian window, σ 1.5, zero padding 5, "same" size, every channel on
// its own, C1 = (0.01·L)², C2 = (0.03·L)², the mean over every pixel and channel of the batch),
// each with its backward to the first image. The math of both is at the top of the kernel file
// and in docs/kernels.md ("Image losses").
//
// Images are float batches of `count` images, each height × width × channels, row-major and
// interleaved (element ((b·H + y)·W + x)·C + c): the rasterizer's output layout. Values are
// expected in [0, L] (L = data_range, 1 by default).
//
// Gradients: grad = (accumulate ? grad : 0) + grad_scale · ∂value/∂a, so the reference's
// 100·L1 + 50·(1 − SSIM) sums into one buffer (grad_scale 100, then −50 with accumulate).
// The returned values are reduced on the device in a fixed order (host/ocl/reduce.hpp): the same
// bits on every run and at every thread count.
#include <cstddef>
#include <string>

#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"
#include "host/ocl/kernel.hpp"
#include "host/ocl/reduce.hpp"

namespace ctrlavatar::render {

struct ImageShape {
  size_t count = 1, height = 0, width = 0, channels = 3;
  size_t elements() const { return count * height * width * channels; }
  // Throws std::invalid_argument naming `what` when a size is 0 or the batch is too large for
  // 32-bit indices.
  void validate(const char* what) const;
};

constexpr int kSsimWindow = 11;
constexpr double kSsimSigma = 1.5;
// The normalised 1-D Gaussian g (the window is g⊗g): g[i] ∝ exp(−(i − 5)²/(2σ²)), Σ g = 1.
const double* ssim_gaussian();

class ImageLosses {
 public:
  // `options` are extra kernel build options (tests pass -DCTRLAVATAR_MUTATE_BACKWARD=1).
  explicit ImageLosses(ocl::Context& ctx, const std::string& options = {});

  // mean |a − b|; with grad, also its gradient with respect to a (see the top of this file).
  float l1(const ocl::Buffer<float>& a, const ocl::Buffer<float>& b, const ImageShape& shape,
           ocl::Buffer<float>* grad = nullptr, float grad_scale = 1.0f, bool accumulate = false);

  // mean SSIM map of (a, b); with grad, also its gradient with respect to a.
  float ssim(const ocl::Buffer<float>& a, const ocl::Buffer<float>& b, const ImageShape& shape,
             ocl::Buffer<float>* grad = nullptr, float grad_scale = 1.0f, bool accumulate = false,
             float data_range = 1.0f);

  // Fills the internal scratch with NaN (tests: nothing may read what was not written).
  void poison_scratch();

  // Floating-point operations of one call (forward; forward + backward), for the benchmark.
  static double ssim_flops(const ImageShape& shape, bool backward);

 private:
  void check(const ocl::Buffer<float>& a, const ocl::Buffer<float>& b, const ImageShape& shape,
             const ocl::Buffer<float>* grad, const char* what) const;
  ocl::Buffer<float>& scratch(ocl::Buffer<float>& buf, size_t count, const char* label);

  ocl::Context& ctx_;
  ocl::Reducer reducer_;
  ocl::Kernel l1_diff_, l1_backward_, hblur_, vblur_map_, hblur3_, vblur_grad_;
  ocl::Buffer<float> gauss_;
  ocl::Buffer<float> diff_, moments_, map_, coef_, coef_h_;
};

}  // namespace ctrlavatar::render
