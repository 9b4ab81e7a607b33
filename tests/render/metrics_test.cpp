// Appearance metrics (render/metrics.hpp): PSNR on images with a known answer (a constant offset
// over the covered pixels: 10·log10(1/d²)), the coverage rule (either image), the case the
// reference's uint8 subtraction gets wrong (it wraps: defect 3), SSIM of identical views = 1, the
// LPIPS column, the JSON and the side-by-side PNG read back.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "geometry/io/image_io.hpp"
#include "render/metrics.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;

namespace {

// The reference's PSNR: uint8 images subtracted as uint8 (wrapping modulo 256), then squared.
double psnr_uint8_wrapped(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b) {
  double sum = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    const uint8_t d = uint8_t(a[i] - b[i]);  // what numpy does with two uint8 arrays
    sum += double(d) * double(d);
  }
  const double mse = sum / double(a.size());
  return 10.0 * std::log10(255.0 * 255.0 / mse);
}

std::vector<render::Camera> views(int w, int h, int n) {
  std::vector<render::Camera> c;
  for (int i = 0; i < n; ++i) {
    render::Camera k =
        render::orthographic_camera(w, h, 1.0, Eigen::Vector3d(0, 0, 5), Eigen::Vector3d::Zero());
    k.name = "view" + std::to_string(i);
    c.push_back(k);
  }
  return c;
}

}  // namespace

TEST(Psnr, ConstantOffsetOverCoveredPixelsIsAnalytic) {
  const size_t P = 37;
  std::vector<float> a(3 * P), b(3 * P);
  std::vector<int32_t> ia(P, -1), ib(P, -1);
  const auto base = test::random_floats(3 * P, 3, 0.1f, 0.8f);
  for (size_t p = 0; p < P; ++p) {
    const bool covered = p % 3 != 0;
    if (p % 2)
      ia[p] = covered ? 1 : -1;
    else
      ib[p] = covered ? 2 : -1;
    for (int c = 0; c < 3; ++c) {
      a[3 * p + c] = base[3 * p + c];
      // Uncovered pixels differ hugely: they must not count.
      b[3 * p + c] = covered ? base[3 * p + c] + 0.05f : 0.0f;
    }
  }
  size_t covered = 0;
  const double psnr = render::psnr_covered(a.data(), b.data(), ia.data(), ib.data(), P, 3, &covered);
  size_t want_covered = 0;
  double sum = 0;
  for (size_t p = 0; p < P; ++p)
    if (p % 3 != 0) {
      ++want_covered;
      for (int c = 0; c < 3; ++c) sum += std::pow(double(b[3 * p + c]) - double(a[3 * p + c]), 2);
    }
  EXPECT_EQ(covered, want_covered);
  EXPECT_NEAR(psnr, 10.0 * std::log10(double(3 * want_covered) / sum), 1e-9);
  EXPECT_NEAR(psnr, 10.0 * std::log10(1.0 / (0.05 * 0.05)), 1e-4);  // ≈ 26.02 dB
  EXPECT_TRUE(std::isinf(render::psnr_covered(a.data(), a.data(), ia.data(), ib.data(), P, 3)));
  std::vector<int32_t> none(P, -1);
  EXPECT_TRUE(std::isnan(render::psnr_covered(a.data(), b.data(), none.data(), none.data(), P, 3)));
}

TEST(Psnr, FloatIsRightWhereTheReferencesUint8SubtractionWraps) {
  // Ours is 10 levels BELOW the truth everywhere: the uint8 difference wraps to 246.
  const size_t n = 3 * 64;
  std::vector<uint8_t> ours(n, 100), truth(n, 110);
  std::vector<float> fo(n), ft(n);
  for (size_t i = 0; i < n; ++i) fo[i] = ours[i] / 255.0f, ft[i] = truth[i] / 255.0f;
  const double right = 10.0 * std::log10(255.0 * 255.0 / 100.0);  // 28.13 dB
  const double ours_psnr = render::psnr_covered(fo.data(), ft.data(), nullptr, nullptr, 64, 3);
  EXPECT_NEAR(ours_psnr, right, 1e-4);
  const double wrapped = psnr_uint8_wrapped(ours, truth);
  EXPECT_LT(wrapped, 1.0);  // 246² ≈ 60516: the reference reports 0.03 dB
  // The other direction does not wrap: the reference is only right by luck of the sign.
  EXPECT_NEAR(psnr_uint8_wrapped(truth, ours), right, 1e-9);
}

TEST(AppearanceMetrics, PerViewAndOverallSsimOfIdenticalViewsIsOne) {
  auto& ctx = test::context();
  const int W = 23, H = 17, V = 3;
  const auto cams = views(W, H, V);
  const size_t pixels = size_t(W) * H;
  const auto img = test::random_floats(V * pixels * 3, 8, 0.05f, 0.95f);
  std::vector<int32_t> ids(V * pixels, 0);
  for (size_t i = 0; i < ids.size(); i += 5) ids[i] = -1;
  auto other = img;
  for (size_t i = pixels * 3; i < 2 * pixels * 3; ++i)
    other[i] = std::min(1.0f, other[i] + 0.1f);  // view 1 only
  const auto m = render::appearance_metrics(ctx, cams, other, ids, img, ids);
  ASSERT_EQ(m.views.size(), 3u);
  EXPECT_TRUE(std::isinf(m.views[0].psnr));
  EXPECT_NEAR(m.views[0].ssim, 1.0, 1e-6);
  EXPECT_NEAR(m.views[2].ssim, 1.0, 1e-6);
  EXPECT_LT(m.views[1].ssim, 0.99);
  EXPECT_GT(m.views[1].psnr, 19.0);
  EXPECT_LT(m.views[1].psnr, 21.0);  // ~0.1 offset, less where clamped at 1
  size_t want_covered = 0;
  for (size_t p = pixels; p < 2 * pixels; ++p) want_covered += ids[p] >= 0;
  EXPECT_EQ(m.views[1].covered_pixels, want_covered);
  EXPECT_NEAR(m.ssim, (m.views[0].ssim + m.views[1].ssim + m.views[2].ssim) / 3, 1e-12);
  EXPECT_FALSE(m.lpips.has_value());
  EXPECT_NE(m.lpips_note.find("no weights file"), std::string::npos) << m.lpips_note;
  const auto j = m.to_json();
  EXPECT_EQ(j["views"][0]["psnr"], "inf");
  EXPECT_TRUE(j["lpips"].is_null());
  EXPECT_EQ(j["views"][1]["view"], "view1");
  EXPECT_THROW(render::appearance_metrics(ctx, cams, other, ids, img, ids, "no-such-lpips.bin"),
               std::exception);
  EXPECT_THROW(render::appearance_metrics(ctx, cams, std::vector<float>(5), ids, img, ids),
               std::invalid_argument);
}

TEST(SideBySide, ThreePanelsReadBack) {
  const int W = 5, H = 3;
  std::vector<float> a(W * H * 3), b(W * H * 3);
  for (size_t i = 0; i < a.size(); ++i) a[i] = 0.8f, b[i] = 0.2f;
  const auto dir = test::temp_dir("side_by_side");
  render::write_side_by_side(dir / "front.png", a.data(), b.data(), W, H);
  const auto img = geometry::read_rgb_image(dir / "front.png");
  EXPECT_EQ(img.width, 3 * W);
  EXPECT_EQ(img.height, H);
  EXPECT_EQ(img.at(1, 1, 0), 204);          // ours 0.8
  EXPECT_EQ(img.at(W + 1, 1, 0), 51);       // truth 0.2
  EXPECT_EQ(img.at(2 * W + 1, 1, 0), 153);  // |0.8 − 0.2|
  size_t files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) files += e.is_regular_file();
  EXPECT_EQ(files, 1u) << "a temporary file was left behind";
}
