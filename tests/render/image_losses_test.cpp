// L1 and SSIM on the device (render/image_losses.hpp) against float64 host references
// (tests/render/loss_reference.hpp) and central finite differences of them; a mutated backward
// that the check catches; poisoned outputs; bit-identical reruns.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "render/image_losses.hpp"
#include "tests/render/loss_reference.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using render::ImageLosses;
using render::ImageShape;

namespace {

struct Pair {
  ImageShape s;
  std::vector<float> a, b;
};

// a uniform in (0, 1); b = a + noise, clamped: a realistic SSIM around 0.3–0.8.
Pair make_pair(ImageShape s, unsigned seed, float noise = 0.25f) {
  Pair p{s, test::random_floats(s.elements(), seed, 0.0f, 1.0f), {}};
  const auto n = test::random_floats(s.elements(), seed + 1, -noise, noise);
  p.b.resize(p.a.size());
  for (size_t i = 0; i < p.a.size(); ++i) p.b[i] = std::min(1.0f, std::max(0.0f, p.a[i] + n[i]));
  return p;
}

std::vector<double> dbl(const std::vector<float>& v) { return {v.begin(), v.end()}; }

// The indices a finite-difference check visits: the corners of every image and channel, then a stride.
std::vector<size_t> probe_indices(const ImageShape& s, size_t want) {
  std::vector<size_t> idx;
  for (size_t b = 0; b < s.count; ++b)
    for (size_t c = 0; c < s.channels; ++c) {
      idx.push_back(((b * s.height) * s.width) * s.channels + c);
      idx.push_back(((b * s.height + s.height - 1) * s.width + s.width - 1) * s.channels + c);
    }
  const size_t step = std::max<size_t>(1, s.elements() / want);
  for (size_t i = step / 2; i < s.elements(); i += step) idx.push_back(i);
  return idx;
}

struct DeviceResult {
  float value = 0;
  std::vector<float> grad;
};

enum class Loss { L1, Ssim };

DeviceResult run_device(ImageLosses& losses, Loss which, const Pair& p, float scale = 1.0f) {
  auto& ctx = test::context();
  ocl::Buffer<float> a(ctx, p.a, "a"), b(ctx, p.b, "b"), g(ctx, p.a.size(), "grad");
  g.poison(ctx.queue());
  losses.poison_scratch();  // scratch left from an earlier call must not be read either
  DeviceResult r;
  r.value = which == Loss::L1 ? losses.l1(a, b, p.s, &g, scale) : losses.ssim(a, b, p.s, &g, scale);
  r.grad = g.download(ctx.queue());
  return r;
}

double host_value(Loss which, const std::vector<double>& a, const Pair& p) {
  return which == Loss::L1 ? lossref::l1(a, dbl(p.b)) : lossref::ssim(a, dbl(p.b), p.s);
}

// Relative L2 error of the device gradient against central differences at the probe indices.
double gradient_error(Loss which, const Pair& p, const std::vector<float>& grad, size_t probes, double h) {
  std::vector<double> a = dbl(p.a);
  double num = 0, den = 0;
  for (size_t i : probe_indices(p.s, probes)) {
    const double x0 = a[i];
    a[i] = x0 + h;
    const double fp = host_value(which, a, p);
    a[i] = x0 - h;
    const double fm = host_value(which, a, p);
    a[i] = x0;
    const double fd = (fp - fm) / (2 * h);
    EXPECT_TRUE(std::isfinite(grad[i])) << "gradient " << i << " not written";
    num += (grad[i] - fd) * (grad[i] - fd);
    den += fd * fd;
  }
  EXPECT_GT(den, 0.0);
  const double err = std::sqrt(num / den);
  std::printf("relative gradient error %.3g\n", err);
  return err;
}

bool same_bits(const std::vector<float>& x, const std::vector<float>& y) {
  return x.size() == y.size() && std::memcmp(x.data(), y.data(), x.size() * sizeof(float)) == 0;
}

}  // namespace

TEST(Ssim, OfAnImageWithItselfIsOneAndStationary) {
  auto& ctx = test::context();
  ImageLosses losses(ctx);
  const ImageShape s{2, 19, 23, 3};
  const auto a = test::random_floats(s.elements(), 3, 0.0f, 1.0f);
  ocl::Buffer<float> da(ctx, a, "a"), db(ctx, a, "b"), g(ctx, a.size(), "grad");
  g.poison(ctx.queue());
  EXPECT_NEAR(losses.ssim(da, db, s, &g), 1.0f, 1e-6);
  // SSIM is at its maximum: every gradient entry ~0 (an SSIM gradient of distinct images is ~1/n).
  for (float v : g.download(ctx.queue())) ASSERT_LE(std::fabs(v), 1e-3f / float(s.elements()));
}

TEST(Ssim, MatchesFloat64HostOnRandomOddImages) {
  auto& ctx = test::context();
  ImageLosses losses(ctx);
  // odd sizes, one smaller than the window, one channel, four channels
  for (ImageShape s : {ImageShape{2, 13, 17, 3}, ImageShape{1, 7, 5, 1}, ImageShape{3, 24, 31, 4}}) {
    const Pair p = make_pair(s, 11 + unsigned(s.width));
    ocl::Buffer<float> a(ctx, p.a, "a"), b(ctx, p.b, "b");
    const double want = lossref::ssim(dbl(p.a), dbl(p.b), s);
    const float got = losses.ssim(a, b, s);
    EXPECT_NEAR(got, want, 2e-6) << s.count << "×" << s.height << "×" << s.width << "×" << s.channels;
    EXPECT_LT(want, 0.95);  // the images differ: not the trivial SSIM = 1
  }
}

TEST(Ssim, DataRangeScalesTheConstants) {
  auto& ctx = test::context();
  ImageLosses losses(ctx);
  const ImageShape s{1, 12, 9, 3};
  Pair p = make_pair(s, 5);
  for (auto& v : p.a) v *= 255.0f;
  for (auto& v : p.b) v *= 255.0f;
  ocl::Buffer<float> a(ctx, p.a, "a"), b(ctx, p.b, "b");
  EXPECT_NEAR(losses.ssim(a, b, s, nullptr, 1.0f, false, 255.0f), lossref::ssim(dbl(p.a), dbl(p.b), s, 255.0),
              2e-5);
}

TEST(Ssim, GradientMatchesFiniteDifferencesAndAMutationIsCaught) {
  const Pair p = make_pair({2, 15, 13, 3}, 21);
  ImageLosses losses(test::context());
  const auto r = run_device(losses, Loss::Ssim, p);
  const double err = gradient_error(Loss::Ssim, p, r.grad, 60, 1e-5);
  EXPECT_LT(err, 1e-4);
  for (float v : r.grad) ASSERT_TRUE(std::isfinite(v));

  ImageLosses mutated(test::context(), "-DCTRLAVATAR_MUTATE_BACKWARD=1");
  const auto m = run_device(mutated, Loss::Ssim, p);
  EXPECT_EQ(m.value, r.value);  // the forward is untouched
  EXPECT_GT(gradient_error(Loss::Ssim, p, m.grad, 60, 1e-5), 1e-2) << "the mutated backward passed the check";
}

TEST(L1, ValueAndGradientMatchTheHostAndAMutationIsCaught) {
  const Pair p = make_pair({3, 9, 11, 3}, 31);
  ImageLosses losses(test::context());
  const auto r = run_device(losses, Loss::L1, p, 2.5f);
  EXPECT_NEAR(r.value, lossref::l1(dbl(p.a), dbl(p.b)), 1e-6);
  std::vector<float> g1(r.grad.size());
  for (size_t i = 0; i < g1.size(); ++i) g1[i] = r.grad[i] / 2.5f;
  EXPECT_LT(gradient_error(Loss::L1, p, g1, 100, 1e-6), 1e-5);

  ImageLosses mutated(test::context(), "-DCTRLAVATAR_MUTATE_BACKWARD=1");
  const auto m = run_device(mutated, Loss::L1, p, 2.5f);
  for (size_t i = 0; i < g1.size(); ++i) g1[i] = m.grad[i] / 2.5f;
  EXPECT_GT(gradient_error(Loss::L1, p, g1, 100, 1e-6), 0.1);
}

TEST(ImageLosses, AccumulateSumsTheWeightedTerms) {
  // 100·L1 + 50·(1 − SSIM): the reference's photometric loss, one gradient buffer.
  auto& ctx = test::context();
  ImageLosses losses(ctx);
  const Pair p = make_pair({2, 11, 14, 3}, 41);
  const auto l1 = run_device(losses, Loss::L1, p, 100.0f);
  const auto ss = run_device(losses, Loss::Ssim, p, -50.0f);
  ocl::Buffer<float> a(ctx, p.a, "a"), b(ctx, p.b, "b"), g(ctx, p.a.size(), "grad");
  g.poison(ctx.queue());
  losses.l1(a, b, p.s, &g, 100.0f, false);
  losses.ssim(a, b, p.s, &g, -50.0f, true);
  const auto both = g.download(ctx.queue());
  for (size_t i = 0; i < both.size(); ++i) ASSERT_EQ(both[i], l1.grad[i] + ss.grad[i]) << i;
}

TEST(ImageLosses, RerunsAreBitIdentical) {
  ImageLosses losses(test::context());
  const Pair p = make_pair({2, 33, 27, 3}, 51);
  for (Loss which : {Loss::L1, Loss::Ssim}) {
    const auto r1 = run_device(losses, which, p);
    const auto r2 = run_device(losses, which, p);
    EXPECT_EQ(std::memcmp(&r1.value, &r2.value, sizeof(float)), 0);
    EXPECT_TRUE(same_bits(r1.grad, r2.grad));
  }
}

TEST(ImageLosses, RejectsBadShapesAndBuffers) {
  auto& ctx = test::context();
  ImageLosses losses(ctx);
  ocl::Buffer<float> a(ctx, 30, "a"), b(ctx, 30, "b");
  a.fill(ctx.queue(), 0.5f);
  b.fill(ctx.queue(), 0.5f);
  EXPECT_THROW(losses.ssim(a, b, ImageShape{1, 0, 10, 3}), std::invalid_argument);
  EXPECT_THROW(losses.l1(a, b, ImageShape{1, 4, 4, 3}), std::invalid_argument);  // 48 > 30 elements
  EXPECT_THROW(losses.ssim(a, b, ImageShape{1, 2, 5, 3}, nullptr, 1.0f, false, 0.0f), std::invalid_argument);
  try {
    losses.l1(a, b, ImageShape{1, 4, 4, 3});
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("image a"), std::string::npos) << e.what();
  }
}
