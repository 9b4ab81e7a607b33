#pragma once
// A device tensor: one Buffer<float> and a shape, row-major (slab, point, feature).
//
// A tensor holds `slabs` blocks of points × features. Slab 0 is the primal value; slabs 1..S-1,
// when present, are forward-mode tangents (∂value/∂x_k for the k-th seeded input direction), so
// one layer call propagates a value and its Jacobian columns together (see nn/mlp.hpp). Linear
// maps act on every slab alike (bias on slab 0 only); nonlinear ones couple them.
#include <string>
#include <vector>

#include "host/base/errors.hpp"
#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"

namespace ctrlavatar::nn {

class Tensor {
 public:
  Tensor() = default;
  Tensor(ocl::Context& ctx, size_t points, size_t features, size_t slabs, std::string label) {
    reshape(ctx, points, features, slabs, std::move(label));
  }
  // Tensor from host data (slab-major, size points·features·slabs).
  Tensor(ocl::Context& ctx, const std::vector<float>& data, size_t points, size_t features, size_t slabs,
         std::string label)
      : Tensor(ctx, points, features, slabs, std::move(label)) {
    upload(ctx.queue(), data);
  }

  // Gives the tensor this shape; the buffer is reallocated only when the element count changes.
  // Contents are undefined afterwards (never assume zeros).
  void reshape(ocl::Context& ctx, size_t points, size_t features, size_t slabs, std::string label = {}) {
    if (label.empty()) label = buffer_.label().empty() ? "tensor" : buffer_.label();
    const size_t n = points * features * slabs;
    if (n != buffer_.size() || buffer_.empty() || label != buffer_.label())
      buffer_ = ocl::Buffer<float>(ctx, n == 0 ? 1 : n, std::move(label));
    points_ = points;
    features_ = features;
    slabs_ = slabs;
  }

  size_t points() const { return points_; }
  size_t features() const { return features_; }
  size_t slabs() const { return slabs_; }
  size_t rows() const { return points_ * slabs_; }
  size_t slab_size() const { return points_ * features_; }
  size_t size() const { return points_ * features_ * slabs_; }
  bool empty() const { return size() == 0; }

  ocl::Buffer<float>& buffer() { return buffer_; }
  const ocl::Buffer<float>& buffer() const { return buffer_; }
  std::string describe() const {
    return "tensor '" + buffer_.label() + "' " + std::to_string(slabs_) + "×" + std::to_string(points_) +
           "×" + std::to_string(features_);
  }

  void upload(ocl::Queue& q, const std::vector<float>& data) {
    if (data.size() != size())
      throw ArgumentError("upload to " + describe() + ": host data has " + std::to_string(data.size()) +
                          " elements");
    buffer_.upload(q, data.data(), data.size(), 0);
  }
  std::vector<float> download(ocl::Queue& q) const {
    std::vector<float> out(size());
    buffer_.download(q, out.data(), out.size(), 0);
    return out;
  }
  void poison(ocl::Queue& q) { buffer_.poison(q); }

 private:
  ocl::Buffer<float> buffer_;
  size_t points_ = 0, features_ = 0, slabs_ = 1;
};

}  // namespace ctrlavatar::nn
