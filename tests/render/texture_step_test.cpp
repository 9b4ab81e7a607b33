// One texture step (render/texture_step.hpp) end to end against float64 references: the colours of
// the field (tests/nn/reference.hpp), the image as the barycentric blend of the posed mesh's
// pixels (the coverage and barycentrics taken from the device render: they do not depend on the
// colours), 100·L1 + 50·(1 − SSIM) (tests/render/loss_reference.hpp); its parameter gradient
// against central differences; mutated field and rasterizer backwards that the check catches;
// bit-identical reruns; a NaN that stops the step with a named error; the schedule; the ground
// truth helper on vertex colours and on a texture.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "geometry/mesh/analytic_meshes.hpp"
#include "geometry/mesh/mesh.hpp"
#include "render/ground_truth.hpp"
#include "render/texture_step.hpp"
#include "tests/nn/reference.hpp"
#include "tests/render/loss_reference.hpp"
#include "tests/render/raster_scenes.hpp"
#include "tests/render/texture_scene.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using render::ColourField;
using render::TextureFrame;
using render::TextureStep;
using test::make_scene;
using test::Scene;
using test::small_config;

namespace {

// The float64 loss of parameters θ given the device's coverage.
struct HostLoss {
  nn::MlpConfig c;
  nnref::HT in;
  std::vector<uint32_t> tris;
  std::vector<int32_t> ids;
  std::vector<float> barys;  // (b1, b2) per pixel
  std::vector<double> target;
  render::ImageShape shape;
  const render::VggWeights* vgg = nullptr;  // the perceptual term, when on
  double operator()(const std::vector<double>& params) const {
    const auto col = nnref::mlp(c, params, in);
    const size_t P = ids.size();
    std::vector<double> img(3 * P, 1.0);
    for (size_t p = 0; p < P; ++p) {
      if (ids[p] < 0) continue;
      const double b1 = barys[2 * p], b2 = barys[2 * p + 1], b0 = 1.0 - b1 - b2;
      const uint32_t* t = &tris[3 * size_t(ids[p])];
      for (int k = 0; k < 3; ++k)
        img[3 * p + k] = b0 * col.at(0, t[0], k) + b1 * col.at(0, t[1], k) + b2 * col.at(0, t[2], k);
    }
    double loss = 100.0 * lossref::l1(img, target) + 50.0 * (1.0 - lossref::ssim(img, target, shape));
    if (vgg) loss += 5.0 * lossref::perceptual({shape, img}, {shape, target}, *vgg);
    return loss;
  }
};

struct StepCheck {
  test::Check grad;
  double device_loss = 0, host_loss = 0;
};

// A VGG16 of the same structure with few channels (as tests/render/vgg_test.cpp's), He-scaled.
render::VggWeights small_vgg(unsigned seed) {
  const std::vector<size_t> ch{3, 4, 5, 6, 6, 7, 8, 7, 6, 8, 5};
  render::VggWeights w;
  w.source = "random";
  for (size_t l = 0; l < render::kVggConvs; ++l) {
    render::VggConvWeights c;
    c.cin = ch[l], c.cout = ch[l + 1];
    const float sc = std::sqrt(2.0f / float(9 * c.cin));
    c.weight = test::random_floats(c.cout * c.cin * 9, seed + 7 * unsigned(l), -1.7f * sc, 1.7f * sc);
    c.bias = test::random_floats(c.cout, seed + 7 * unsigned(l) + 1, -0.1f, 0.1f);
    w.convs.push_back(c);
  }
  return w;
}

StepCheck check_step(const std::string& field_options, const std::string& raster_options,
                     const render::VggWeights* vgg = nullptr) {
  auto& ctx = test::context();
  Scene s = make_scene();
  ColourField f(ctx, small_config(), field_options);
  f.initialize(ctx, 21);
  render::TextureStepOptions o;
  o.raster_options = raster_options;
  if (vgg) {
    o.vgg_weights = test::temp_dir("texture_vgg") / "vgg.bin";
    render::write_vgg_weights(o.vgg_weights, *vgg);
  }
  TextureStep step(ctx, f, s.x, s.n, s.tris, o);
  EXPECT_EQ(step.perceptual_on(), vgg != nullptr) << step.perceptual_message();
  f.store().grads().poison(ctx.queue());  // the loss must zero them itself
  const auto terms = step.loss(ctx, s.frame, true);
  const auto grads = f.store().download_grads(ctx.queue());
  // The step evaluated only the vertices its views see; the reference below evaluates every one.
  EXPECT_GT(step.last_rows(), 0u);
  EXPECT_LT(step.last_rows(), f.vertex_count()) << "every vertex is visible: the rows path is not exercised";
  // ...and the field is whole again: a forward after the step colours every vertex.
  EXPECT_EQ(f.row_count(), f.vertex_count());
  size_t outside = 0;
  for (float c : f.forward(ctx).download(ctx.queue())) outside += !(c > 0.0f && c < 1.0f);
  EXPECT_EQ(outside, 0u) << "colours outside (0, 1) after the step";
  HostLoss h;
  h.c = f.config();
  h.in = nnref::HT(s.x.size() / 3, 6);
  for (size_t v = 0; v < s.x.size() / 3; ++v)
    for (int k = 0; k < 3; ++k) h.in.at(0, v, k) = s.x[3 * v + k], h.in.at(0, v, 3 + k) = s.n[3 * v + k];
  h.tris = s.tris;
  h.ids = step.last_ids(ctx);
  const auto b = step.rasterizer().barycentrics_buffer().download(ctx.queue());
  for (size_t p = 0; p < h.ids.size(); ++p) h.barys.push_back(b[p].s[0]), h.barys.push_back(b[p].s[1]);
  h.target = test::to_double(s.frame.images);
  h.shape = {4, size_t(s.frame.cameras[0].height), size_t(s.frame.cameras[0].width), 3};
  h.vgg = vgg;
  auto params = test::to_double(f.store().download_params(ctx.queue()));
  StepCheck out;
  out.device_loss = terms.total;
  out.host_loss = h(params);
  std::vector<size_t> idx;
  for (const auto& v : f.store().views()) {
    const size_t stride = std::max<size_t>(1, v.count / 12);
    for (size_t k = stride / 2; k < v.count; k += stride) idx.push_back(v.offset + k);
  }
  std::vector<double> got, want;
  for (size_t i : idx) {
    got.push_back(grads[i]);
    want.push_back(test::finite_differences(params, i, i + 1, [&] { return h(params); })[0]);
  }
  out.grad = test::compare(got, want, "texture step dL/dθ", 1e-4);
  return out;
}

}  // namespace

TEST(TextureStep, LossAndGradientMatchTheFloat64Reference) {
  const auto c = check_step("", "");
  EXPECT_NEAR(c.device_loss, c.host_loss, 1e-4 * std::fabs(c.host_loss));
  EXPECT_GRAD_OK(c.grad);
}

TEST(TextureStep, WithThePerceptualTermToo) {
  const auto w = small_vgg(60);
  const auto c = check_step("", "", &w);
  EXPECT_NEAR(c.device_loss, c.host_loss, 1e-4 * std::fabs(c.host_loss));
  EXPECT_GRAD_OK(c.grad);
  // The term weighs in (else the check above would say nothing about it).
  const auto plain = check_step("", "");
  EXPECT_GT(c.device_loss - plain.device_loss, 0.05 * plain.device_loss)
      << c.device_loss << " vs " << plain.device_loss;
}

TEST(TextureStep, MutatedFieldBackwardIsCaught) {
  const auto c = check_step("-DCTRLAVATAR_MUTATE_BACKWARD=1", "");
  EXPECT_GT(c.grad.failed, 0u) << "a field backward without the blue channel passed the check";
}

TEST(TextureStep, MutatedRasterBackwardIsCaught) {
  const auto c = check_step("", "-DCTRLAVATAR_MUTATE_BACKWARD=1");
  EXPECT_GT(c.grad.failed, 0u) << "a broken rasterizer backward passed the check";
}

TEST(TextureStep, StepsLowerTheLossAndRerunBitIdentically) {
  auto& ctx = test::context();
  std::vector<std::vector<float>> params;
  for (int run = 0; run < 2; ++run) {
    Scene s = make_scene();
    ColourField f(ctx, small_config());
    f.initialize(ctx, 4);
    TextureStep step(ctx, f, s.x, s.n, s.tris);
    EXPECT_FALSE(step.perceptual_on());
    EXPECT_NE(step.perceptual_message().find("off"), std::string::npos) << step.perceptual_message();
    const double first = step.step(ctx, s.frame).total;
    render::TextureTerms last;
    for (int i = 0; i < 15; ++i) last = step.step(ctx, s.frame);
    EXPECT_LT(last.total, first);
    EXPECT_GT(last.ms.total(), 0.0);
    EXPECT_EQ(step.adam().steps(), 16u);
    params.push_back(f.store().download_params(ctx.queue()));
  }
  EXPECT_EQ(params[0], params[1]);
}

TEST(TextureStep, SameBitsOnOneAndTwoPoclThreads) {
  auto& ctx = test::context();
  Scene s = make_scene();
  ColourField f(ctx, small_config());
  f.initialize(ctx, 4);
  TextureStep step(ctx, f, s.x, s.n, s.tris);
  for (int i = 0; i < 5; ++i) step.step(ctx, s.frame);
  char here[80];
  std::snprintf(here, sizeof here, "params=%016llx image=%016llx",
                static_cast<unsigned long long>(test::fnv(f.store().download_params(ctx.queue()))),
                static_cast<unsigned long long>(test::fnv(step.last_images(ctx))));
  for (const char* threads : {"1", "2"}) {
    std::string out;
    const int status = test::run_command(
        std::string("POCL_MAX_PTHREAD_COUNT=") + threads + " " + CTRLAVATAR_TEXTURE_PROBE, out);
    ASSERT_EQ(status, 0) << out;
    EXPECT_EQ(out.substr(0, out.find('\n')), std::string(here)) << "POCL_MAX_PTHREAD_COUNT=" << threads;
  }
}

TEST(TextureStep, NonFiniteStopsWithANamedErrorAndKeepsTheParameters) {
  auto& ctx = test::context();
  Scene s = make_scene();
  ColourField f(ctx, small_config());
  f.initialize(ctx, 4);
  TextureStep step(ctx, f, s.x, s.n, s.tris);
  step.step(ctx, s.frame);
  // A NaN in one weight of the output layer: the colours are NaN, so is the loss.
  auto p = f.store().download_params(ctx.queue());
  const auto& view = f.store().view("colour.l6.bias");
  p[view.offset] = NAN;
  f.store().upload_params(ctx.queue(), p);
  try {
    step.step(ctx, s.frame);
    FAIL() << "a NaN parameter went through the step";
  } catch (const render::NonFiniteTextureLoss& e) {
    EXPECT_NE(std::string(e.what()).find("texture step 2 on frame 'random'"), std::string::npos) << e.what();
  }
  const auto after = f.store().download_params(ctx.queue());
  for (size_t i = 0; i < p.size(); ++i) {
    if (i == view.offset) continue;
    ASSERT_EQ(after[i], p[i]) << "parameter " << i << " changed";
  }
  EXPECT_EQ(step.adam().steps(), 1u);
}

TEST(TextureStep, BadFramesAreNamed) {
  auto& ctx = test::context();
  Scene s = make_scene();
  ColourField f(ctx, small_config());
  TextureStep step(ctx, f, s.x, s.n, s.tris);
  TextureFrame bad = s.frame;
  bad.images.pop_back();
  bad.name = "frame_7";
  try {
    step.step(ctx, bad);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("texture frame 'frame_7': images"), std::string::npos) << e.what();
  }
  bad = s.frame;
  bad.positions.resize(6);
  EXPECT_THROW(step.step(ctx, bad), std::invalid_argument);
}

TEST(TextureStep, RasterizerUpdatesEqualAFreshMesh) {
  // set_positions + set_attributes (the step's per-step path) render the same bits as set_mesh.
  auto& ctx = test::context();
  Scene s = make_scene(23);
  const auto colours = test::random_floats(s.x.size(), 31, 0.0f, 1.0f);
  render::RasterMesh m;
  m.positions = s.x, m.triangles = s.tris, m.channels = 3, m.attributes.assign(s.x.size(), 0.5f);
  render::Rasterizer updated(ctx), fresh(ctx);
  updated.set_mesh(m);
  updated.set_positions(s.posed);
  updated.set_attributes(ocl::Buffer<float>(ctx, colours, "colours"));
  m.positions = s.posed, m.attributes = colours;
  fresh.set_mesh(m);
  const auto a = updated.render(s.frame.cameras, {1, 1, 1}), b = fresh.render(s.frame.cameras, {1, 1, 1});
  EXPECT_EQ(a.image, b.image);
  EXPECT_EQ(a.ids, b.ids);
  EXPECT_THROW(updated.set_positions(std::vector<float>(6, 0.0f)), std::invalid_argument);
  EXPECT_THROW(updated.set_attributes(ocl::Buffer<float>(ctx, 5, "short")), std::invalid_argument);
}

TEST(TextureStep, ScheduleIsTheReferencesScaled) {
  const auto full = render::texture_schedule(4, 1.0);
  EXPECT_EQ(full.size(), 200u + 500u * 4u);
  EXPECT_EQ(full[199], 0u);
  EXPECT_EQ(full[200 + 4 * 499 + 3], 3u);
  const auto small = render::texture_schedule(3, 0.01);  // 2 on frame 0, then 5 epochs
  EXPECT_EQ(small.size(), 2u + 15u);
  EXPECT_TRUE(render::texture_schedule(3, 0.0).empty());
  EXPECT_THROW(render::texture_schedule(0, 1.0), std::invalid_argument);
}

TEST(GroundTruth, RendersVertexColoursAndTexturesFromFourViews) {
  auto& ctx = test::context();
  auto scan = geometry::uv_sphere(0.4, 8, 12, true);  // colours follow the position
  float lo[3], hi[3];
  geometry::bounds(scan, lo, hi);
  const auto cams = render::texture_views(lo, hi, 33);
  ASSERT_EQ(cams.size(), 4u);
  EXPECT_EQ(cams[0].name, "front");
  const auto gt = render::render_scan(ctx, scan, cams);
  ASSERT_EQ(gt.images.size(), 4u * 33 * 33 * 3);
  // The centre pixel of every view is on the sphere, the corners are white background.
  for (int v = 0; v < 4; ++v) {
    EXPECT_GE(gt.ids[size_t(v) * 33 * 33 + 16 * 33 + 16], 0) << cams[size_t(v)].name;
    EXPECT_EQ(gt.ids[size_t(v) * 33 * 33], -1);
    EXPECT_EQ(gt.images[size_t(v) * 33 * 33 * 3], 1.0f);
  }
  // Blue is 200/255 everywhere on the sphere.
  const size_t c = (16 * 33 + 16) * 3;
  EXPECT_NEAR(gt.images[c + 2], 200.0 / 255.0, 1e-5);
  // A texture instead: a constant one gives a constant image where covered.
  for (size_t i = 0; i < scan.vertex_count(); ++i) scan.uvs.insert(scan.uvs.end(), {0.5f, 0.5f});
  render::RasterTexture tex;
  tex.width = tex.height = 4, tex.channels = 3;
  tex.texels.assign(48, 0.25f);
  const auto gt2 = render::render_scan(ctx, scan, cams, tex);
  EXPECT_NEAR(gt2.images[c], 0.25f, 1e-6);
  EXPECT_EQ(gt2.ids, gt.ids);
  scan.colors.clear();
  EXPECT_THROW(render::render_scan(ctx, scan, cams), std::invalid_argument);
}
