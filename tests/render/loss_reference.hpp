#pragma once
// Float64 host references of the image losses and the VGG layers (render/image_losses.hpp,
// render/vgg.hpp), written the direct way (a 2-D 11×11 window, a 3×3 convolution loop), not as a
// copy of the device's separable / im2col code. Gradients are never taken from here but from
// central differences of these functions.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <functional>
#include <vector>

#include "render/image_losses.hpp"
#include "render/vgg.hpp"

namespace ctrlavatar::lossref {

using render::ImageShape;

inline double at(const std::vector<double>& x, const ImageShape& s, size_t b, long y, long xx, size_t c) {
  if (y < 0 || xx < 0 || y >= long(s.height) || xx >= long(s.width)) return 0.0;
  return x[((b * s.height + size_t(y)) * s.width + size_t(xx)) * s.channels + c];
}

inline double l1(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += std::fabs(a[i] - b[i]);
  return s / double(a.size());
}

// The reference SSIM: a 2-D Gaussian window, zero padding, mean of the map.
inline double ssim(const std::vector<double>& a, const std::vector<double>& b, const ImageShape& s,
                   double L = 1.0) {
  const double* g = render::ssim_gaussian();
  const double C1 = (0.01 * L) * (0.01 * L), C2 = (0.03 * L) * (0.03 * L);
  double total = 0;
  for (size_t n = 0; n < s.count; ++n)
    for (long y = 0; y < long(s.height); ++y)
      for (long x = 0; x < long(s.width); ++x)
        for (size_t c = 0; c < s.channels; ++c) {
          double ma = 0, mb = 0, maa = 0, mbb = 0, mab = 0;
          for (int dy = -5; dy <= 5; ++dy)
            for (int dx = -5; dx <= 5; ++dx) {
              const double w = g[dy + 5] * g[dx + 5];
              const double u = at(a, s, n, y + dy, x + dx, c), v = at(b, s, n, y + dy, x + dx, c);
              ma += w * u;
              mb += w * v;
              maa += w * u * u;
              mbb += w * v * v;
              mab += w * u * v;
            }
          const double saa = maa - ma * ma, sbb = mbb - mb * mb, sab = mab - ma * mb;
          total += (2 * ma * mb + C1) * (2 * sab + C2) / ((ma * ma + mb * mb + C1) * (saa + sbb + C2));
        }
  return total / double(s.elements());
}

// A feature map: count × height × width × channels, interleaved.
struct Map {
  ImageShape s;
  std::vector<double> v;
};

// y = ReLU(conv3×3(x, W, pad 1) + bias); W in torch's order [cout][cin][3][3].
inline Map conv_relu(const Map& x, const std::vector<double>& W, const std::vector<double>& bias, size_t cout,
                     bool relu = true) {
  Map y{x.s, {}};
  y.s.channels = cout;
  y.v.assign(y.s.elements(), 0.0);
  const size_t cin = x.s.channels;
  for (size_t n = 0; n < x.s.count; ++n)
    for (long i = 0; i < long(x.s.height); ++i)
      for (long j = 0; j < long(x.s.width); ++j)
        for (size_t o = 0; o < cout; ++o) {
          double acc = bias[o];
          for (size_t c = 0; c < cin; ++c)
            for (int ky = 0; ky < 3; ++ky)
              for (int kx = 0; kx < 3; ++kx)
                acc += W[((o * cin + c) * 3 + ky) * 3 + kx] * at(x.v, x.s, n, i + ky - 1, j + kx - 1, c);
          y.v[((n * x.s.height + size_t(i)) * x.s.width + size_t(j)) * cout + o] =
              relu ? std::max(acc, 0.0) : acc;
        }
  return y;
}

// 2×2 max-pool, stride 2, floor (a trailing odd row or column is dropped).
inline Map maxpool(const Map& x) {
  Map y{x.s, {}};
  y.s.height = x.s.height / 2;
  y.s.width = x.s.width / 2;
  y.v.assign(y.s.elements(), 0.0);
  for (size_t n = 0; n < y.s.count; ++n)
    for (size_t i = 0; i < y.s.height; ++i)
      for (size_t j = 0; j < y.s.width; ++j)
        for (size_t c = 0; c < y.s.channels; ++c) {
          double m = -INFINITY;
          for (int d = 0; d < 4; ++d)
            m = std::max(m, at(x.v, x.s, n, long(2 * i + d / 2), long(2 * j + d % 2), c));
          y.v[((n * y.s.height + i) * y.s.width + j) * y.s.channels + c] = m;
        }
  return y;
}

// The VGG input: halved by a 2×2 average above 512 px (either side), then (x − mean)/std.
inline Map prepare(const Map& x) {
  const bool halve = std::max(x.s.height, x.s.width) > render::kVggHalveAbove;
  Map y{x.s, {}};
  if (halve) {
    y.s.height /= 2;
    y.s.width /= 2;
  }
  y.v.assign(y.s.elements(), 0.0);
  for (size_t n = 0; n < y.s.count; ++n)
    for (size_t i = 0; i < y.s.height; ++i)
      for (size_t j = 0; j < y.s.width; ++j)
        for (size_t c = 0; c < y.s.channels; ++c) {
          double v = 0;
          if (halve) {
            for (int d = 0; d < 4; ++d)
              v += 0.25 * at(x.v, x.s, n, long(2 * i + d / 2), long(2 * j + d % 2), c);
          } else {
            v = at(x.v, x.s, n, long(i), long(j), c);
          }
          y.v[((n * y.s.height + i) * y.s.width + j) * y.s.channels + c] =
              (v - render::kImagenetMean[c]) / render::kImagenetStd[c];
        }
  return y;
}

// The feature maps the perceptual loss compares (relu1_2, relu2_2, relu3_3, relu4_3).
inline std::vector<Map> vgg_features(const Map& image, const render::VggWeights& w) {
  std::vector<Map> out;
  Map x = prepare(image);
  for (size_t l = 0; l < w.convs.size(); ++l) {
    const auto& c = w.convs[l];
    x = conv_relu(x, {c.weight.begin(), c.weight.end()}, {c.bias.begin(), c.bias.end()}, c.cout);
    if (render::vgg_block_end(l)) {
      out.push_back(x);
      if (l + 1 < w.convs.size()) x = maxpool(x);
    }
  }
  return out;
}

inline double perceptual(const Map& a, const Map& b, const render::VggWeights& w) {
  const auto fa = vgg_features(a, w), fb = vgg_features(b, w);
  double loss = 0;
  for (size_t k = 0; k < fa.size(); ++k) loss += l1(fa[k].v, fb[k].v);
  return loss;
}

}  // namespace ctrlavatar::lossref
