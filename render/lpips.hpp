#pragma once
// LPIPS (Zhang et al. 2018, the "vgg" network, version 0.1) as an appearance metric: forward only.
//   x      = (2·I − 1 − shift) / scale       I in [0, 1] → [−1, 1] (REFERENCE.md defect 4: the
//            reference fed [0, 1]), then LPIPS's ScalingLayer: shift (−0.030, −0.088, −0.188),
//            scale (0.458, 0.448, 0.450)
//   φ_l    = VGG16 ReLU features relu1_2, relu2_2, relu3_3, relu4_3, relu5_3 (13 convolutions,
//            2×2 max-pools after conv1_2, 2_2, 3_3, 4_3; the layers of render/vgg.hpp plus conv5)
//   φ̂_l   = φ_l / (‖φ_l‖₂ over channels + 1e−10) per pixel
//   d      = Σ_l mean over pixels of Σ_c w_{l,c} (φ̂_l(a) − φ̂_l(b))_c²     (w ≥ 0: the "lin" heads)
// The convolutions run on the device (render/vgg.hpp's VggOps: im2col + GEMM + ReLU, max-pool);
// the normalisation and heads on the host in float64, one image pair at a time.
//
// Weights: a file of the learned heads and the VGG16 they were trained on (docs/formats.md
// "LPIPS weights", with the recipe from the lpips package): 8 bytes "CALPIPS\n", uint32 version
// (1), uint32 13, then per convolution uint32 cout, cin, 3, 3, float32 weight[cout][cin][3][3],
// float32 bias[cout]; then uint32 5 and per head uint32 channels (the cout of its layer), float32
// w[channels] (finite, ≥ 0); little-endian, nothing after. Any channel counts with this structure.
#include <filesystem>
#include <string>
#include <vector>

#include "host/ocl/context.hpp"
#include "render/vgg.hpp"

namespace ctrlavatar::render {

constexpr size_t kLpipsConvs = 13, kLpipsHeads = 5;
constexpr double kLpipsShift[3] = {-0.030, -0.088, -0.188};
constexpr double kLpipsScale[3] = {0.458, 0.448, 0.450};
// Whether conv l (0-based, of 13) ends a block: its ReLU output is compared (heads in this order).
constexpr bool lpips_block_end(size_t l) { return l == 1 || l == 3 || l == 6 || l == 9 || l == 12; }

struct LpipsWeights {
  std::string source;
  std::vector<VggConvWeights> convs;      // 13
  std::vector<std::vector<float>> heads;  // 5, each of its layer's cout
};

// Throws geometry::LoadError naming the file and the field on any problem.
LpipsWeights read_lpips_weights(const std::filesystem::path& path);
// Temporary name, then rename. Throws std::invalid_argument on an inconsistent set.
void write_lpips_weights(const std::filesystem::path& path, const LpipsWeights& weights);

class Lpips {
 public:
  Lpips(ocl::Context& ctx, const LpipsWeights& weights);
  // The distance of two RGB images (height × width × 3 interleaved, values in [0, 1]).
  double distance(const float* a, const float* b, size_t height, size_t width);
  const std::string& source() const { return source_; }

 private:
  ocl::Context& ctx_;
  VggOps ops_;
  std::vector<VggOps::Conv> convs_;
  std::vector<std::vector<double>> heads_;
  std::string source_;
  ocl::Buffer<float> x_, y_, p_;
};

}  // namespace ctrlavatar::render
