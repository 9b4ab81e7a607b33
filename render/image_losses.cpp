#include "render/image_losses.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

namespace ctrlavatar::render {

void ImageShape::validate(const char* what) const {
  if (count == 0 || height == 0 || width == 0 || channels == 0)
    throw std::invalid_argument(std::string(what) + ": empty image batch (" + std::to_string(count) + " × " +
                                std::to_string(height) + " × " + std::to_string(width) + " × " +
                                std::to_string(channels) + ")");
  // Every index in the kernels is a 32-bit uint, the moments buffer holds 5 per element.
  if (elements() > std::numeric_limits<unsigned>::max() / 5)
    throw std::invalid_argument(std::string(what) + ": image batch of " + std::to_string(elements()) +
                                " elements is too large for one call; split the batch");
}

const double* ssim_gaussian() {
  static const std::vector<double> g = [] {
    std::vector<double> v(kSsimWindow);
    double sum = 0.0;
    for (int i = 0; i < kSsimWindow; ++i) {
      const double d = i - kSsimWindow / 2;
      v[i] = std::exp(-d * d / (2.0 * kSsimSigma * kSsimSigma));
      sum += v[i];
    }
    for (double& x : v) x /= sum;
    return v;
  }();
  return g.data();
}

ImageLosses::ImageLosses(ocl::Context& ctx, const std::string& options)
    : ctx_(ctx),
      reducer_(ctx),
      l1_diff_(ctx.program("render_image_loss.cl", options), "render_l1_diff"),
      l1_backward_(ctx.program("render_image_loss.cl", options), "render_l1_backward"),
      hblur_(ctx.program("render_image_loss.cl", options), "render_ssim_hblur"),
      vblur_map_(ctx.program("render_image_loss.cl", options), "render_ssim_vblur_map"),
      hblur3_(ctx.program("render_image_loss.cl", options), "render_ssim_hblur3"),
      vblur_grad_(ctx.program("render_image_loss.cl", options), "render_ssim_vblur_grad") {
  std::vector<float> g(kSsimWindow);
  for (int i = 0; i < kSsimWindow; ++i) g[i] = static_cast<float>(ssim_gaussian()[i]);
  gauss_ = ocl::Buffer<float>(ctx, g, "ssim gaussian", CL_MEM_READ_ONLY);
}

void ImageLosses::check(const ocl::Buffer<float>& a, const ocl::Buffer<float>& b, const ImageShape& shape,
                        const ocl::Buffer<float>* grad, const char* what) const {
  shape.validate(what);
  const size_t n = shape.elements();
  auto need = [&](const ocl::Buffer<float>& x, const char* which) {
    if (x.size() < n)
      throw std::invalid_argument(std::string(what) + ": " + which + " (" + x.describe() +
                                  ") is smaller than the " + std::to_string(n) + " elements of the batch");
  };
  need(a, "image a");
  need(b, "image b");
  if (grad) need(*grad, "gradient");
}

ocl::Buffer<float>& ImageLosses::scratch(ocl::Buffer<float>& buf, size_t count, const char* label) {
  if (buf.size() < count) buf = ocl::Buffer<float>(ctx_, count, label);
  return buf;
}

float ImageLosses::l1(const ocl::Buffer<float>& a, const ocl::Buffer<float>& b, const ImageShape& shape,
                      ocl::Buffer<float>* grad, float grad_scale, bool accumulate) {
  check(a, b, shape, grad, "L1 loss");
  const auto n = static_cast<cl_uint>(shape.elements());
  auto& d = scratch(diff_, n, "l1 difference");
  l1_diff_.set_args(a, b, n, d).launch1d(ctx_.queue(), n);
  const float sum = reducer_.reduce(d, ocl::ReduceOp::SumOfAbs, n);
  if (grad) {
    const float scale = grad_scale / static_cast<float>(n);
    l1_backward_.set_args(a, b, n, scale, static_cast<cl_uint>(accumulate), *grad).launch1d(ctx_.queue(), n);
  }
  return sum / static_cast<float>(n);
}

float ImageLosses::ssim(const ocl::Buffer<float>& a, const ocl::Buffer<float>& b, const ImageShape& shape,
                        ocl::Buffer<float>* grad, float grad_scale, bool accumulate, float data_range) {
  check(a, b, shape, grad, "SSIM");
  if (!(data_range > 0.0f) || !std::isfinite(data_range))
    throw std::invalid_argument("SSIM: data range must be positive and finite, got " +
                                std::to_string(data_range));
  const auto n = static_cast<cl_uint>(shape.elements());
  const auto H = static_cast<cl_uint>(shape.height), W = static_cast<cl_uint>(shape.width),
             C = static_cast<cl_uint>(shape.channels);
  const float C1 = (0.01f * data_range) * (0.01f * data_range);
  const float C2 = (0.03f * data_range) * (0.03f * data_range);
  auto& h = scratch(moments_, 5 * size_t(n), "ssim moments");
  auto& S = scratch(map_, n, "ssim map");
  auto& coef = scratch(coef_, grad ? 3 * size_t(n) : 1, "ssim derivatives");
  auto& q = ctx_.queue();
  const size_t vectors = (size_t(n) + 15) / 16;  // the SSIM passes run 16 elements per work-item
  hblur_.set_args(a, b, W, C, n, gauss_, h).launch1d(q, vectors);
  const float scale = grad_scale / static_cast<float>(n);
  vblur_map_.set_args(h, H, W, C, n, gauss_, C1, C2, scale, static_cast<cl_uint>(grad != nullptr), S, coef)
      .launch1d(q, vectors);
  const float sum = reducer_.reduce(S, ocl::ReduceOp::Sum, n);
  if (grad) {
    auto& h3 = scratch(coef_h_, 3 * size_t(n), "ssim derivatives, horizontal");
    hblur3_.set_args(coef, W, C, n, gauss_, h3).launch1d(q, vectors);
    vblur_grad_.set_args(h3, a, b, H, W, C, n, gauss_, static_cast<cl_uint>(accumulate), *grad)
        .launch1d(q, vectors);
  }
  return sum / static_cast<float>(n);
}

void ImageLosses::poison_scratch() {
  for (auto* b : {&diff_, &moments_, &map_, &coef_, &coef_h_})
    if (!b->empty()) b->poison(ctx_.queue());
}

double ImageLosses::ssim_flops(const ImageShape& shape, bool backward) {
  const double n = static_cast<double>(shape.elements());
  // forward: 5 moments × 11 taps × 2 passes × 2 flops + the map (~25 flops)
  double f = n * (5 * 11 * 2 * 2 + 3 + 25);
  // backward: the derivatives (~15), 3 maps × 11 taps × 2 passes × 2 flops, the chain rule (5)
  if (backward) f += n * (15 + 3 * 11 * 2 * 2 + 5);
  return f;
}

}  // namespace ctrlavatar::render
