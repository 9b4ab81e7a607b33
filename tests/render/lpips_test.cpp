// LPIPS (render/lpips.hpp) against a float64 host reference built from tests/render/loss_reference.hpp's
// convolution and pool (small random channels, odd sizes down to conv5 at 2×2); the [−1, 1] input
// mapping (the reference implementation fed [0, 1]: defect 4 — the device matches the right
// mapping and not that one); identical images at distance 0; the weight file's round trip and its
// errors; LPIPS in the appearance metrics.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <vector>

#include "geometry/io/load_error.hpp"
#include "render/lpips.hpp"
#include "render/metrics.hpp"
#include "tests/render/loss_reference.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using lossref::Map;

namespace {

render::LpipsWeights small_lpips(unsigned seed) {
  const std::vector<size_t> ch{3, 4, 5, 5, 6, 6, 7, 6, 7, 8, 6, 5, 6, 7};
  render::LpipsWeights w;
  w.source = "random";
  for (size_t l = 0; l < render::kLpipsConvs; ++l) {
    render::VggConvWeights c;
    c.cin = ch[l], c.cout = ch[l + 1];
    const float s = std::sqrt(2.0f / float(9 * c.cin));
    c.weight = test::random_floats(c.cout * c.cin * 9, seed + 7 * unsigned(l), -1.7f * s, 1.7f * s);
    c.bias = test::random_floats(c.cout, seed + 7 * unsigned(l) + 1, -0.1f, 0.1f);
    w.convs.push_back(c);
    if (render::lpips_block_end(l))
      w.heads.push_back(test::random_floats(c.cout, seed + 100 + unsigned(l), 0.05f, 1.0f));
  }
  return w;
}

// The definition, directly: map, features, unit-normalise per pixel, weighted squared differences.
double lpips_reference(const std::vector<float>& a, const std::vector<float>& b, size_t H, size_t W,
                       const render::LpipsWeights& w, bool minus_one_to_one = true) {
  auto features = [&](const std::vector<float>& img) {
    Map x{{1, H, W, 3}, {}};
    for (size_t i = 0; i < img.size(); ++i) {
      const size_t c = i % 3;
      const double v = minus_one_to_one ? 2.0 * img[i] - 1.0 : double(img[i]);
      x.v.push_back((v - render::kLpipsShift[c]) / render::kLpipsScale[c]);
    }
    std::vector<Map> out;
    for (size_t l = 0; l < render::kLpipsConvs; ++l) {
      const auto& c = w.convs[l];
      x = lossref::conv_relu(x, {c.weight.begin(), c.weight.end()}, {c.bias.begin(), c.bias.end()}, c.cout);
      if (render::lpips_block_end(l)) {
        out.push_back(x);
        if (l + 1 < render::kLpipsConvs) x = lossref::maxpool(x);
      }
    }
    return out;
  };
  const auto fa = features(a), fb = features(b);
  double total = 0;
  for (size_t h = 0; h < fa.size(); ++h) {
    const size_t C = fa[h].s.channels, P = fa[h].s.height * fa[h].s.width;
    double sum = 0;
    for (size_t p = 0; p < P; ++p) {
      double na = 0, nb = 0;
      for (size_t c = 0; c < C; ++c)
        na += fa[h].v[p * C + c] * fa[h].v[p * C + c], nb += fb[h].v[p * C + c] * fb[h].v[p * C + c];
      na = std::sqrt(na) + 1e-10, nb = std::sqrt(nb) + 1e-10;
      for (size_t c = 0; c < C; ++c) {
        const double d = fa[h].v[p * C + c] / na - fb[h].v[p * C + c] / nb;
        sum += w.heads[h][c] * d * d;
      }
    }
    total += sum / double(P);
  }
  return total;
}

}  // namespace

TEST(Lpips, MatchesTheFloat64DefinitionOnMinusOneToOne) {
  auto& ctx = test::context();
  const size_t H = 37, W = 41;
  const auto w = small_lpips(3);
  const auto a = test::random_floats(H * W * 3, 10, 0.0f, 1.0f);
  auto b = a;
  const auto noise = test::random_floats(b.size(), 11, -0.2f, 0.2f);
  for (size_t i = 0; i < b.size(); ++i) b[i] = std::min(1.0f, std::max(0.0f, b[i] + noise[i]));
  render::Lpips net(ctx, w);
  const double got = net.distance(a.data(), b.data(), H, W);
  const double want = lpips_reference(a, b, H, W, w);
  const double wrong = lpips_reference(a, b, H, W, w, false);  // the reference implementation's [0, 1]
  EXPECT_GT(want, 0.0);
  EXPECT_NEAR(got, want, 1e-4 * want);
  EXPECT_GT(std::fabs(wrong - want), 1e-2 * want) << "the test cannot tell the two mappings apart";
  EXPECT_EQ(net.distance(a.data(), a.data(), H, W), 0.0);
  // Rerun: same bits.
  EXPECT_EQ(net.distance(a.data(), b.data(), H, W), got);
}

TEST(Lpips, WeightFileRoundTripsAndNamesItsErrors) {
  const auto dir = test::temp_dir("lpips_weights");
  const auto w = small_lpips(5);
  render::write_lpips_weights(dir / "lpips.bin", w);
  const auto r = render::read_lpips_weights(dir / "lpips.bin");
  ASSERT_EQ(r.convs.size(), 13u);
  ASSERT_EQ(r.heads.size(), 5u);
  EXPECT_EQ(r.convs[12].weight, w.convs[12].weight);
  EXPECT_EQ(r.heads[4], w.heads[4]);
  auto expect_error = [&](const render::LpipsWeights& bad, const std::string& field) {
    render::write_lpips_weights(dir / "bad.bin", bad);
    try {
      render::read_lpips_weights(dir / "bad.bin");
      ADD_FAILURE() << "accepted a file with a bad " << field;
    } catch (const geometry::LoadError& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  auto bad = w;
  bad.heads[2][1] = -0.5f;
  expect_error(bad, "lin2 weight");
  bad = w;
  bad.heads[1].pop_back();
  expect_error(bad, "lin1 channels");
  // Truncated.
  std::ifstream in(dir / "lpips.bin", std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::ofstream(dir / "short.bin", std::ios::binary) << bytes.substr(0, bytes.size() - 3);
  try {
    render::read_lpips_weights(dir / "short.bin");
    ADD_FAILURE() << "accepted a truncated file";
  } catch (const geometry::LoadError& e) {
    EXPECT_NE(std::string(e.what()).find("lin4 weight"), std::string::npos) << e.what();
  }
}

TEST(Lpips, InTheAppearanceMetrics) {
  auto& ctx = test::context();
  const auto dir = test::temp_dir("lpips_metrics");
  const auto w = small_lpips(7);
  render::write_lpips_weights(dir / "lpips.bin", w);
  const int S = 33;
  std::vector<render::Camera> cams;
  for (int i = 0; i < 2; ++i) {
    auto c = render::orthographic_camera(S, S, 1.0, Eigen::Vector3d(0, 0, 5), Eigen::Vector3d::Zero());
    c.name = i ? "back" : "front";
    cams.push_back(c);
  }
  const size_t px = size_t(S) * S;
  const auto a = test::random_floats(2 * px * 3, 20, 0.0f, 1.0f);
  const auto b = test::random_floats(2 * px * 3, 21, 0.0f, 1.0f);
  std::vector<int32_t> ids(2 * px, 0);
  const auto m = render::appearance_metrics(ctx, cams, a, ids, b, ids, dir / "lpips.bin");
  ASSERT_TRUE(m.lpips.has_value());
  ASSERT_TRUE(m.views[1].lpips.has_value());
  const std::vector<float> a1(a.begin() + long(px * 3), a.end()), b1(b.begin() + long(px * 3), b.end());
  EXPECT_NEAR(*m.views[1].lpips, lpips_reference(a1, b1, S, S, w), 1e-4 * *m.views[1].lpips);
  EXPECT_NEAR(*m.lpips, 0.5 * (*m.views[0].lpips + *m.views[1].lpips), 1e-12);
  EXPECT_NE(m.lpips_note.find("[-1, 1]"), std::string::npos) << m.lpips_note;
  EXPECT_TRUE(m.to_json()["views"][0]["lpips"].is_number());
}
