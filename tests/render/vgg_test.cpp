// The VGG16 layers and perceptual loss on the device (render/vgg.hpp) against float64 host
// references (tests/render/loss_reference.hpp): conv 3×3 + bias + ReLU through im2col + nn/'s
// GEMM, max-pool, the input preparation (halving above 512 px, ImageNet normalisation), a whole
// small random-weight network written to a weight file and read back; gradients against central
// finite differences of the host functions; a mutated col2im that the check catches; poisoned
// outputs; bit-identical reruns; the loader's errors on broken files.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <random>
#include <stdexcept>
#include <vector>

#include "geometry/io/load_error.hpp"
#include "host/base/sha256.hpp"
#include "render/vgg.hpp"
#include "tests/render/loss_reference.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using lossref::Map;
using render::ImageShape;
using render::VggOps;

namespace {

std::vector<double> dbl(const std::vector<float>& v) { return {v.begin(), v.end()}; }

render::VggConvWeights random_conv(size_t cin, size_t cout, unsigned seed) {
  render::VggConvWeights c;
  c.cin = cin;
  c.cout = cout;
  const float s = std::sqrt(2.0f / float(9 * cin));  // He scaling: activations neither vanish nor blow up
  c.weight = test::random_floats(cout * cin * 9, seed, -1.7f * s, 1.7f * s);
  c.bias = test::random_floats(cout, seed + 1, -0.1f, 0.1f);
  return c;
}

// A VGG16 with few channels and the same structure.
render::VggWeights small_vgg(unsigned seed) {
  const std::vector<size_t> ch{3,  4, 5, 6, 6, 7,
                               16, 7, 6, 8, 5};  // conv3_3 → 16: conv4_1 takes the float16 path
  render::VggWeights w;
  w.source = "random";
  for (size_t l = 0; l < render::kVggConvs; ++l)
    w.convs.push_back(random_conv(ch[l], ch[l + 1], seed + 7 * l));
  return w;
}

// Relative L2 error of `grad` against central differences of f at the probe indices of x.
double fd_error(const std::function<double(const std::vector<double>&)>& f, std::vector<double> x,
                const std::vector<float>& grad, size_t probes, double h = 1e-6) {
  double num = 0, den = 0;
  const size_t step = std::max<size_t>(1, x.size() / probes);
  std::vector<size_t> idx{0, x.size() - 1};
  for (size_t i = step / 2; i < x.size(); i += step) idx.push_back(i);
  for (size_t i : idx) {
    const double x0 = x[i];
    x[i] = x0 + h;
    const double fp = f(x);
    x[i] = x0 - h;
    const double fm = f(x);
    x[i] = x0;
    const double fd = (fp - fm) / (2 * h);
    EXPECT_TRUE(std::isfinite(grad[i])) << "gradient " << i << " not written";
    num += (grad[i] - fd) * (grad[i] - fd);
    den += fd * fd;
  }
  EXPECT_GT(den, 0.0);
  const double err = std::sqrt(num / den);
  std::printf("relative gradient error %.3g over %zu probes\n", err, idx.size());
  return err;
}

double dot(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += a[i] * b[i];
  return s;
}

double max_rel_diff(const std::vector<float>& got, const std::vector<double>& want) {
  double scale = 1e-30, worst = 0;
  for (double v : want) scale = std::max(scale, std::fabs(v));
  for (size_t i = 0; i < want.size(); ++i) {
    if (!std::isfinite(got[i])) return INFINITY;
    worst = std::max(worst, std::fabs(got[i] - want[i]));
  }
  return worst / scale;
}

struct ConvCase {
  ImageShape in;
  size_t cout;
  size_t budget;  // im2col bytes: small to force several chunks
};

// Forward and input gradient of one conv layer; returns the gradient's FD error.
double check_conv(const ConvCase& cc, const std::string& options, unsigned seed) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  VggOps ops(ctx, options);
  ops.set_im2col_budget(cc.budget);
  const auto w = random_conv(cc.in.channels, cc.cout, seed);
  const auto conv = ops.upload(w);
  const auto x = test::random_floats(cc.in.elements(), seed + 2, -1.0f, 1.0f);
  ImageShape out = cc.in;
  out.channels = cc.cout;
  const auto r = test::random_floats(out.elements(), seed + 3, -1.0f, 1.0f);  // L = Σ r·y
  ocl::Buffer<float> dx_(ctx, x, "x"), y(ctx, out.elements(), "y"), dy(ctx, r, "dy"), dx(ctx, x.size(), "dx");
  y.poison(q);
  dx.poison(q);
  ops.conv_forward(conv, dx_, cc.in, y);
  const auto W = dbl(w.weight), B = dbl(w.bias);
  const Map want = lossref::conv_relu(Map{cc.in, dbl(x)}, W, B, cc.cout);
  EXPECT_LT(max_rel_diff(y.download(q), want.v), 1e-5);
  ops.poison_scratch();
  ops.conv_backward(conv, dy, y, cc.in, dx);
  const auto R = dbl(r);
  return fd_error(
      [&](const std::vector<double>& xv) {
        return dot(R, lossref::conv_relu(Map{cc.in, xv}, W, B, cc.cout).v);
      },
      dbl(x), dx.download(q), 80);
}

}  // namespace

TEST(VggConv, ForwardAndGradientMatchTheHostAcrossIm2colChunks) {
  // 2 images 9×7, 5 → 6 channels; 6 pixel rows per chunk (not dividing 126): seams inside rows.
  EXPECT_LT(check_conv({{2, 9, 7, 5}, 6, 6 * 45 * 4}, "", 101), 1e-5);
  // one chunk, RGB input, 17 output channels (a GEMM column tail)
  EXPECT_LT(check_conv({{1, 6, 11, 3}, 17, size_t(64) << 20}, "", 102), 1e-5);
  // 32 input channels: the float16 im2col / col2im, 5 pixel rows per chunk
  EXPECT_LT(check_conv({{2, 7, 9, 32}, 5, 5 * 9 * 32 * 4}, "", 103), 1e-5);
}

TEST(VggConv, AMutatedCol2imIsCaught) {
  EXPECT_GT(check_conv({{2, 9, 7, 5}, 6, 6 * 45 * 4}, "-DCTRLAVATAR_MUTATE_BACKWARD=1", 101), 1e-2);
  EXPECT_GT(check_conv({{2, 7, 9, 32}, 5, 5 * 9 * 32 * 4}, "-DCTRLAVATAR_MUTATE_BACKWARD=1", 103), 1e-2);
}

TEST(VggPool, ForwardAndGradientMatchTheHostWithOddSizes) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  VggOps ops(ctx);
  const ImageShape in{2, 7, 9, 3};  // a dropped row and column
  const auto x = test::random_floats(in.elements(), 201, -1.0f, 1.0f);
  ImageShape out = in;
  out.height /= 2;
  out.width /= 2;
  const auto r = test::random_floats(out.elements(), 202, -1.0f, 1.0f);
  ocl::Buffer<float> dxin(ctx, x, "x"), y(ctx, out.elements(), "y"), dy(ctx, r, "dy"),
      dx(ctx, x.size(), "dx");
  y.poison(q);
  dx.poison(q);
  ops.pool_forward(dxin, in, y);
  const Map want = lossref::maxpool(Map{in, dbl(x)});
  EXPECT_EQ(max_rel_diff(y.download(q), want.v), 0.0);  // a max is exact
  ops.pool_backward(dy, dxin, in, dx);
  const auto R = dbl(r);
  const auto g = dx.download(q);
  EXPECT_LT(fd_error(
                [&](const std::vector<double>& xv) {
                  return dot(R, lossref::maxpool(Map{in, xv}).v);
                },
                dbl(x), g, 400),
            1e-6);
  // the dropped last row gets no gradient
  for (size_t j = 0; j < in.width * in.channels; ++j)
    EXPECT_EQ(g[(in.height - 1) * in.width * in.channels + j], 0.0f);
  ImageShape tiny{1, 1, 4, 3};
  ocl::Buffer<float> t(ctx, 12, "tiny"), ty(ctx, 12, "tiny out");
  EXPECT_THROW(ops.pool_forward(t, tiny, ty), std::invalid_argument);
}

TEST(VggPrepare, HalvesAbove512AndNormalisesWithItsGradient) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  VggOps ops(ctx);
  for (ImageShape in : {ImageShape{2, 513, 5, 3}, ImageShape{1, 6, 7, 3}}) {
    const ImageShape out = VggOps::prepared_shape(in);
    EXPECT_EQ(out.height, in.height > 512 ? in.height / 2 : in.height);
    const auto x = test::random_floats(in.elements(), 301, 0.0f, 1.0f);
    const auto r = test::random_floats(out.elements(), 302, -1.0f, 1.0f);
    ocl::Buffer<float> bx(ctx, x, "x"), y(ctx, out.elements(), "y"), dy(ctx, r, "dy"),
        dx(ctx, x.size(), "dx");
    y.poison(q);
    dx.poison(q);
    ops.prepare_forward(bx, in, y);
    EXPECT_LT(max_rel_diff(y.download(q), lossref::prepare(Map{in, dbl(x)}).v), 1e-6);
    ops.prepare_backward(dy, in, dx, false);
    const auto R = dbl(r);
    EXPECT_LT(fd_error(
                  [&](const std::vector<double>& xv) {
                    return dot(R, lossref::prepare(Map{in, xv}).v);
                  },
                  dbl(x), dx.download(q), 200),
              1e-6);
  }
}

namespace {

struct Net {
  render::VggWeights w;
  std::filesystem::path file;
};

Net write_small_net() {
  Net n{small_vgg(401), test::temp_dir("vgg") / "small_vgg.bin"};
  render::write_vgg_weights(n.file, n.w);
  return n;
}

}  // namespace

TEST(VggPerceptual, RandomWeightFileMatchesTheHostForwardAndGradient) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const Net net = write_small_net();
  std::string message;
  auto vgg = render::make_perceptual_loss(ctx, net.file, message);
  ASSERT_TRUE(vgg);
  EXPECT_NE(message.find("on"), std::string::npos) << message;
  const auto read = render::read_vgg_weights(net.file);
  ASSERT_EQ(read.convs.size(), net.w.convs.size());
  for (size_t l = 0; l < read.convs.size(); ++l) EXPECT_EQ(read.convs[l].weight, net.w.convs[l].weight);

  const ImageShape s{2, 21, 18, 3};
  const auto a = test::random_floats(s.elements(), 411, 0.0f, 1.0f);
  auto b = test::random_floats(s.elements(), 412, 0.0f, 1.0f);
  for (size_t i = 0; i < b.size(); ++i) b[i] = 0.5f * (a[i] + b[i]);
  ocl::Buffer<float> da(ctx, a, "a"), db(ctx, b, "b"), g(ctx, a.size(), "grad");

  std::vector<ImageShape> shapes;
  const auto feats = vgg->features(da, s, &shapes);
  const auto want = lossref::vgg_features(Map{s, dbl(a)}, read);
  ASSERT_EQ(feats.size(), 4u);
  for (size_t k = 0; k < 4; ++k) {
    EXPECT_EQ(shapes[k].height, want[k].s.height);
    EXPECT_EQ(shapes[k].width, want[k].s.width);
    EXPECT_LT(max_rel_diff(feats[k], want[k].v), 1e-5) << "block " << k + 1;
  }
  EXPECT_EQ(shapes[3].height, 2u);  // 21 → 10 → 5 → 2

  g.poison(q);
  vgg->poison_scratch();
  const float value = vgg->loss(da, db, s, &g, 5.0f);
  const Map mb{s, dbl(b)};
  EXPECT_NEAR(value, lossref::perceptual(Map{s, dbl(a)}, mb, read), 1e-5);
  std::vector<float> grad = g.download(q);
  for (auto& v : grad) v /= 5.0f;
  EXPECT_LT(fd_error(
                [&](const std::vector<double>& x) {
                  return lossref::perceptual(Map{s, x}, mb, read);
                },
                dbl(a), grad, 60),
            1e-4);

  // the same bits on a rerun, after poisoning again
  const auto first = g.download(q);
  g.poison(q);
  vgg->poison_scratch();
  const float again = vgg->loss(da, db, s, &g, 5.0f);
  EXPECT_EQ(std::memcmp(&value, &again, sizeof(float)), 0);
  const auto second = g.download(q);
  EXPECT_EQ(std::memcmp(first.data(), second.data(), first.size() * sizeof(float)), 0);

  // accumulate adds to what the buffer holds
  vgg->loss(da, db, s, &g, 5.0f, true);
  const auto doubled = g.download(q);
  for (size_t i = 0; i < doubled.size(); ++i) ASSERT_EQ(doubled[i], first[i] + first[i]) << i;

  // the value does not depend on whether the gradient was asked for
  const float no_grad = vgg->loss(da, db, s);
  EXPECT_EQ(std::memcmp(&value, &no_grad, sizeof(float)), 0);

  // a kept target gives the same bits without its forward
  vgg->set_target(db, s);
  EXPECT_TRUE(vgg->has_target());
  g.poison(q);
  const float to_target = vgg->loss_to_target(da, s, &g, 5.0f);
  EXPECT_EQ(std::memcmp(&value, &to_target, sizeof(float)), 0);
  const auto third = g.download(q);
  EXPECT_EQ(std::memcmp(first.data(), third.data(), first.size() * sizeof(float)), 0);
  EXPECT_THROW(vgg->loss_to_target(da, ImageShape{1, 21, 18, 3}, &g), std::logic_error);
  vgg->poison_scratch();
  EXPECT_FALSE(vgg->has_target());
  EXPECT_THROW(vgg->loss_to_target(da, s, &g), std::logic_error);

  // the mutated col2im is caught through the whole network
  render::VggPerceptual mutated(ctx, read, "-DCTRLAVATAR_MUTATE_BACKWARD=1");
  g.poison(q);
  mutated.loss(da, db, s, &g, 1.0f);
  EXPECT_GT(fd_error(
                [&](const std::vector<double>& x) {
                  return lossref::perceptual(Map{s, x}, mb, read);
                },
                dbl(a), g.download(q), 60),
            1e-2);
}

TEST(VggPerceptual, RefusesABatchBeyondTheDeviceMemory) {
  auto& ctx = test::context();
  render::VggWeights w;  // torchvision's channel counts (the values do not matter here)
  const auto ch = render::vgg16_channels();
  for (size_t l = 0; l < render::kVggConvs; ++l) {
    render::VggConvWeights c;
    c.cin = ch[l];
    c.cout = ch[l + 1];
    c.weight.assign(c.cout * c.cin * 9, 0.01f);
    c.bias.assign(c.cout, 0.0f);
    w.convs.push_back(std::move(c));
  }
  render::VggPerceptual vgg(ctx, w);
  const double per_view = double(vgg.activation_bytes({1, 400, 400, 3}));
  EXPECT_GT(per_view, 0.4e9);  // about 0.45 GB per 400² view
  EXPECT_LT(per_view, 0.5e9);
  // 1700 views of 400² (816 M elements, within the 32-bit index limit) need ~770 GB
  ocl::Buffer<float> a(ctx, 48, "a");
  a.fill(ctx.queue(), 0.5f);
  try {
    vgg.loss(a, a, ImageShape{1700, 400, 400, 3});
    ADD_FAILURE() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("fewer views"), std::string::npos) << e.what();
  }
}

TEST(VggPerceptual, WithoutAFileTheTermIsOffAndSaysSo) {
  std::string message;
  EXPECT_FALSE(render::make_perceptual_loss(test::context(), {}, message));
  EXPECT_NE(message.find("off"), std::string::npos) << message;
  EXPECT_NE(message.find("docs/formats.md"), std::string::npos) << message;
}

namespace {

// Expects read_vgg_weights to throw a LoadError naming the file and the field.
void expect_load_error(const std::filesystem::path& file, const std::string& field,
                       const std::string& problem) {
  try {
    render::read_vgg_weights(file);
    ADD_FAILURE() << "no error for " << field;
  } catch (const geometry::LoadError& e) {
    EXPECT_EQ(e.field(), field) << e.what();
    const std::string what = e.what();
    EXPECT_NE(what.find(file.filename().string()), std::string::npos) << what;
    EXPECT_NE(what.find(problem), std::string::npos) << what;
  }
}

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::filesystem::path write_bytes(const std::filesystem::path& dir, const std::string& name,
                                  const std::string& b) {
  const auto p = dir / name;
  std::ofstream(p, std::ios::binary) << b;
  return p;
}

}  // namespace

TEST(VggWeights, BrokenFilesGiveErrorsNamingFileAndField) {
  const Net net = write_small_net();
  const auto dir = net.file.parent_path();
  const std::string good = slurp(net.file);
  auto set_u32 = [](std::string s, size_t at, uint32_t v) {
    for (int i = 0; i < 4; ++i) s[at + i] = static_cast<char>((v >> (8 * i)) & 0xFF);
    return s;
  };
  expect_load_error(dir / "missing.bin", "file", "cannot be opened");
  expect_load_error(write_bytes(dir, "magic.bin", "PK\x03\x04" + good.substr(4)), "magic",
                    "not a ctrlavatar");
  expect_load_error(write_bytes(dir, "short.bin", good.substr(0, 5)), "magic", "file ends");
  expect_load_error(write_bytes(dir, "version.bin", set_u32(good, 8, 2)), "version", "version 2");
  expect_load_error(write_bytes(dir, "layers.bin", set_u32(good, 12, 13)), "layer count", "13 layers");
  // layer 0 header at 16: cout, cin, kh, kw
  expect_load_error(write_bytes(dir, "cin.bin", set_u32(good, 20, 4)), "conv1_1 cin", "expected 3");
  expect_load_error(write_bytes(dir, "kernel.bin", set_u32(good, 24, 5)), "conv1_1 kernel size", "3×3");
  expect_load_error(write_bytes(dir, "cout.bin", set_u32(good, 16, 0)), "conv1_1 cout", "0 channels");
  // conv1_1's cout changed: conv1_2's cin no longer follows
  {
    std::string s = set_u32(good, 16, 4);
    const size_t l1 = 16 + 16 + (4 * 3 * 9 + 4) * 4;
    s = set_u32(s, l1 + 4, 9);
    expect_load_error(write_bytes(dir, "chain.bin", s), "conv1_2 cin", "the previous layer's cout");
  }
  expect_load_error(write_bytes(dir, "truncated.bin", good.substr(0, good.size() - 10)), "conv4_3 bias",
                    "file ends");
  expect_load_error(write_bytes(dir, "trailing.bin", good + "xx"), "end", "2 bytes after");
  {
    std::string s = good;
    const float nan = std::nanf("");
    std::memcpy(&s[32 + 4 * 7], &nan, 4);
    expect_load_error(write_bytes(dir, "nan.bin", s), "conv1_1 weight", "value 7 is not finite");
  }
}

namespace {

// SSIM, L1 and the perceptual loss with their gradients, as one SHA-256 of the result bits.
std::string loss_digest() {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const ImageShape s{2, 37, 29, 3};
  const auto a = test::random_floats(s.elements(), 501, 0.0f, 1.0f);
  const auto b = test::random_floats(s.elements(), 502, 0.0f, 1.0f);
  ocl::Buffer<float> da(ctx, a, "a"), db(ctx, b, "b"), g(ctx, a.size(), "grad");
  render::ImageLosses losses(ctx);
  render::VggPerceptual vgg(ctx, small_vgg(503));
  vgg.ops().set_im2col_budget(4096);  // many chunks
  g.poison(q);
  std::vector<float> out;
  out.push_back(losses.l1(da, db, s, &g, 100.0f));
  out.push_back(losses.ssim(da, db, s, &g, -50.0f, true));
  out.push_back(vgg.loss(da, db, s, &g, 5.0f, true));
  const auto gv = g.download(q);
  out.insert(out.end(), gv.begin(), gv.end());
  return to_hex(sha256(out.data(), out.size() * sizeof(float)));
}

}  // namespace

// Run in a child process by the next test (PoCL reads its thread count at start-up).
TEST(RenderLosses, DISABLED_ProbePrintsTheDigest) {
  std::printf("losses-sha256=%s\n", loss_digest().c_str());
}

TEST(RenderLosses, BitIdenticalAcrossPoclThreadCounts) {
  if (test::context().device().is_gpu()) GTEST_SKIP() << "PoCL thread counts only";
  const std::string here = loss_digest();
  const std::string self = std::filesystem::read_symlink("/proc/self/exe").string();
  for (const char* threads : {"1", "2"}) {
    std::string out;
    const int status = test::run_command(std::string("POCL_MAX_PTHREAD_COUNT=") + threads + " '" + self +
                                             "' --gtest_also_run_disabled_tests"
                                             " --gtest_filter=RenderLosses.DISABLED_ProbePrintsTheDigest",
                                         out);
    ASSERT_EQ(status, 0) << out;
    EXPECT_NE(out.find("losses-sha256=" + here), std::string::npos)
        << "POCL_MAX_PTHREAD_COUNT=" << threads << ": " << out;
  }
}
