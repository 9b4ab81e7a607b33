// bench_losses: the texture stage's image losses on the device (render/image_losses.hpp,
// render/vgg.hpp) — SSIM forward and forward + backward on 4 views, the VGG16-to-relu4_3
// perceptual loss forward (both images) and forward + backward (torchvision's channel counts,
// random weights: the speed does not depend on the values) — each as GFLOP/s beside the FMA peak
// of bench_roofline's fma_peak kernel measured in the same run.
//
// Times are host wall time of the whole call (several kernels and a blocking reduction each),
// median of repeats after warm-up. The SSIM rows are checked against a float64 host SSIM on a small
// image; the VGG rows are not checked here (tests/render/vgg_test.cpp checks every layer and a
// whole network against a float64 host reference).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <map>
#include <random>
#include <stdexcept>
#include <vector>

#include "bench/harness.hpp"
#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"
#include "host/ocl/kernel.hpp"
#include "nn/profile.hpp"
#include "render/image_losses.hpp"
#include "render/vgg.hpp"

using namespace ctrlavatar;
using render::ImageShape;

namespace {

std::vector<float> uniform(size_t n, unsigned seed, float lo, float hi) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> d(lo, hi);
  std::vector<float> v(n);
  for (auto& x : v) x = d(rng);
  return v;
}

// The reference SSIM in float64 with the 2-D window (as tests/render/loss_reference.hpp).
double host_ssim(const std::vector<float>& a, const std::vector<float>& b, const ImageShape& s) {
  const double* g = render::ssim_gaussian();
  const double C1 = 1e-4, C2 = 9e-4;
  double total = 0;
  auto at = [&](const std::vector<float>& x, size_t n, long y, long xx, size_t c) {
    if (y < 0 || xx < 0 || y >= long(s.height) || xx >= long(s.width)) return 0.0;
    return double(x[((n * s.height + size_t(y)) * s.width + size_t(xx)) * s.channels + c]);
  };
  for (size_t n = 0; n < s.count; ++n)
    for (long y = 0; y < long(s.height); ++y)
      for (long x = 0; x < long(s.width); ++x)
        for (size_t c = 0; c < s.channels; ++c) {
          double m[5] = {0, 0, 0, 0, 0};
          for (int dy = -5; dy <= 5; ++dy)
            for (int dx = -5; dx <= 5; ++dx) {
              const double w = g[dy + 5] * g[dx + 5], u = at(a, n, y + dy, x + dx, c),
                           v = at(b, n, y + dy, x + dx, c);
              m[0] += w * u, m[1] += w * v, m[2] += w * u * u, m[3] += w * v * v, m[4] += w * u * v;
            }
          const double sab = m[4] - m[0] * m[1], saa = m[2] - m[0] * m[0], sbb = m[3] - m[1] * m[1];
          total +=
              (2 * m[0] * m[1] + C1) * (2 * sab + C2) / ((m[0] * m[0] + m[1] * m[1] + C1) * (saa + sbb + C2));
        }
  return total / double(s.elements());
}

render::VggWeights random_vgg16(unsigned seed) {
  const auto ch = render::vgg16_channels();
  render::VggWeights w;
  w.source = "random";
  for (size_t l = 0; l < render::kVggConvs; ++l) {
    render::VggConvWeights c;
    c.cin = ch[l];
    c.cout = ch[l + 1];
    const float s = std::sqrt(2.0f / float(9 * c.cin));
    c.weight = uniform(c.cout * c.cin * 9, seed + unsigned(l), -1.7f * s, 1.7f * s);
    c.bias = uniform(c.cout, seed + 100 + unsigned(l), -0.05f, 0.05f);
    w.convs.push_back(std::move(c));
  }
  return w;
}

std::string dims(const ImageShape& s) {
  return std::to_string(s.count) + " × " + std::to_string(s.height) + "×" + std::to_string(s.width) + "×" +
         std::to_string(s.channels);
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const auto opt = bench::parse_options(
        argc, argv,
        "bench_losses: SSIM and the VGG16 perceptual loss, forward and backward, beside the FMA peak");
    auto ctx = ocl::Context::create(opt.device);
    auto& q = ctx->queue();
    bench::Report report("bench_losses", ctx->device());

    const double peak_rate = bench::add_fma_peak(*ctx, opt, report);

    // ---- SSIM: checked on a small image, timed on 4 views ----
    render::ImageLosses losses(*ctx);
    bool ssim_ok = false;
    {
      const ImageShape s{1, 32, 29, 3};
      const auto a = uniform(s.elements(), 1, 0.0f, 1.0f), b = uniform(s.elements(), 2, 0.0f, 1.0f);
      ocl::Buffer<float> da(*ctx, a, "a"), db(*ctx, b, "b");
      ssim_ok = std::fabs(losses.ssim(da, db, s) - host_ssim(a, b, s)) < 2e-6;
      if (!ssim_ok) std::cerr << "bench_losses: SSIM disagrees with the float64 host SSIM\n";
    }
    const ImageShape views = opt.quick ? ImageShape{1, 64, 48, 3} : ImageShape{4, 400, 400, 3};
    const auto a = uniform(views.elements(), 3, 0.0f, 1.0f), b = uniform(views.elements(), 4, 0.0f, 1.0f);
    ocl::Buffer<float> da(*ctx, a, "a"), db(*ctx, b, "b"), g(*ctx, a.size(), "grad");
    for (bool backward : {false, true}) {
      bench::Row r;
      r.kernel = backward ? "ssim forward+backward" : "ssim forward";
      r.size = dims(views);
      r.flops = render::ImageLosses::ssim_flops(views, backward);
      r.bytes = 4.0 * double(views.elements()) * (backward ? 2 + 5 + 1 + 3 + 3 + 3 + 2 + 1 : 2 + 5 + 1);
      r.ms = bench::median_host_ms(
          [&] {
            losses.ssim(da, db, views, backward ? &g : nullptr);
            q.finish();
          },
          opt.warmup, opt.repeats);
      r.reference = "fma float16 (peak)";
      r.reference_rate = peak_rate;
      r.checked = ssim_ok;
      report.add(r);
    }

    // ---- VGG16 to relu4_3, torchvision's channels ----
    const ImageShape img = opt.quick ? ImageShape{1, 48, 40, 3} : ImageShape{1, 400, 400, 3};
    render::VggPerceptual vgg(*ctx, random_vgg16(7));
    const auto va = uniform(img.elements(), 5, 0.0f, 1.0f), vb = uniform(img.elements(), 6, 0.0f, 1.0f);
    ocl::Buffer<float> dva(*ctx, va, "a"), dvb(*ctx, vb, "b"), vg(*ctx, va.size(), "grad");
    const double fwd = vgg.conv_flops(img);
    const int vgg_repeats = opt.quick ? 1 : std::min(opt.repeats, 3);
    for (bool backward : {false, true}) {
      bench::Row r;
      r.kernel = backward ? "vgg16 fwd(a,b)+bwd(a)" : "vgg16 fwd(a,b)";
      char gf[32];
      std::snprintf(gf, sizeof gf, " (%.1f GFLOP/fwd)", fwd / 1e9);
      r.size = dims(img) + gf;
      r.flops = (backward ? 3.0 : 2.0) * fwd;  // two forwards, and the input backward costs one more
      r.ms = bench::median_host_ms(
          [&] {
            vgg.loss(dva, dvb, img, backward ? &vg : nullptr);
            q.finish();
          },
          1, vgg_repeats);
      r.reference = "fma float16 (peak)";
      r.reference_rate = peak_rate;
      r.checked = false;
      report.add(r);
    }
    {  // the texture step's case: the targets' features kept, the render's forward + backward only
      vgg.set_target(dvb, img);
      bench::Row r;
      r.kernel = "vgg16 fwd(a)+bwd(a), kept target";
      char gf[32];
      std::snprintf(gf, sizeof gf, " (%.1f GFLOP/fwd)", fwd / 1e9);
      r.size = dims(img) + gf;
      r.flops = 2.0 * fwd;
      r.ms = bench::median_host_ms(
          [&] {
            vgg.loss_to_target(dva, img, &vg);
            q.finish();
          },
          1, vgg_repeats);
      r.reference = "fma float16 (peak)";
      r.reference_rate = peak_rate;
      r.checked = false;
      report.add(r);
    }
    report.print(std::cout);

    // Where the VGG time goes: one forward(a, b) + backward(a) with every launch's device time.
    nn::profile::enable(true);
    vgg.loss(dva, dvb, img, &vg);
    q.finish();
    const auto records = nn::profile::take();
    nn::profile::enable(false);
    std::map<std::string, std::pair<double, double>> by;  // category → (ms, flops)
    double total_ms = 0;
    for (const auto& r : records) {
      by[r.category].first += r.ms;
      by[r.category].second += r.flops;
      total_ms += r.ms;
    }
    std::cout << "\nVGG16 fwd(a,b)+bwd(a) " << dims(img) << ", device time by kernel (sum " << total_ms
              << " ms):\n";
    for (const auto& [cat, v] : by) {
      char line[160];
      std::snprintf(line, sizeof line, "  %-28s %10.1f ms %5.1f%%  %7.1f GFLOP/s\n", cat.c_str(), v.first,
                    100.0 * v.first / total_ms, v.first > 0 ? v.second / (v.first * 1e6) : 0.0);
      std::cout << line;
    }
    if (!opt.json.empty()) report.write_json(opt.json);
    return ssim_ok ? 0 : 1;
  } catch (const std::exception& e) {
    std::cerr << "bench_losses: " << e.what() << "\n";
    return 1;
  }
}
