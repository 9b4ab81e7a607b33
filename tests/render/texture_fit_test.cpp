// The texture stage's acceptance fit: the colour MLP (nn/configs/colour.json, the reference's
// network, not a per-vertex table) trained with TextureStep on renders of a small textured
// subject in training poses reaches PSNR ≥ 30 dB on HELD-OUT views (45° between the training
// views) of HELD-OUT poses.
// The subject: an ellipsoidal "limb" (0.5 × 1.4 × 0.5 m) bent at its middle by two-bone linear
// blend skinning (the upper half turns about x, weights a smoothstep in canonical height). Its
// scan is the avatar's mesh subdivided once (midpoints of the POSED edges, so the silhouettes
// agree and the test measures colour, not geometry) with a smooth colour pattern of the canonical
// position at every scan vertex: finer colour than the avatar's vertices carry, so the field must
// generalise from renders, not copy values.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <cmath>
#include <cstdio>
#include <map>
#include <vector>

#include "geometry/mesh/analytic_meshes.hpp"
#include "geometry/mesh/mesh.hpp"
#include "render/ground_truth.hpp"
#include "render/metrics.hpp"
#include "render/texture_step.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;

namespace {

struct Limb {
  std::vector<float> x, n;  // canonical
  std::vector<uint32_t> tris;
};

Limb make_limb(int rings, int segments) {
  const auto s = geometry::uv_sphere(1.0, rings, segments);
  Limb l;
  l.tris = s.triangles;
  const size_t V = s.vertex_count();
  geometry::Vertices P(long(V), 3);
  geometry::Triangles T(long(s.triangle_count()), 3);
  for (size_t i = 0; i < V; ++i) {
    // Poles from z to y; semi-axes 0.25, 0.7, 0.25.
    const double px = 0.25 * s.positions[3 * i], py = 0.7 * s.positions[3 * i + 2],
                 pz = 0.25 * s.positions[3 * i + 1];
    P(long(i), 0) = px, P(long(i), 1) = py, P(long(i), 2) = pz;
  }
  for (size_t t = 0; t < s.triangle_count(); ++t) {
    // The axis swap mirrors the mesh: swap two corners to keep it outward.
    T(long(t), 0) = int32_t(s.triangles[3 * t]);
    T(long(t), 1) = int32_t(s.triangles[3 * t + 2]);
    T(long(t), 2) = int32_t(s.triangles[3 * t + 1]);
    l.tris[3 * t + 1] = s.triangles[3 * t + 2], l.tris[3 * t + 2] = s.triangles[3 * t + 1];
  }
  const auto N = geometry::vertex_normals(P, T);
  for (size_t i = 0; i < V; ++i)
    for (int k = 0; k < 3; ++k) l.x.push_back(float(P(long(i), k))), l.n.push_back(float(N(long(i), k)));
  return l;
}

// Two-bone LBS: the upper bone turns by `angle` about x through the joint at the origin.
std::vector<float> pose(const std::vector<float>& x, double angle) {
  std::vector<float> out(x.size());
  const double c = std::cos(angle), s = std::sin(angle);
  for (size_t i = 0; i < x.size() / 3; ++i) {
    const double px = x[3 * i], py = x[3 * i + 1], pz = x[3 * i + 2];
    const double t = std::clamp((py + 0.15) / 0.3, 0.0, 1.0), w = t * t * (3 - 2 * t);
    const double ry = c * py - s * pz, rz = s * py + c * pz;
    out[3 * i] = float(px);
    out[3 * i + 1] = float((1 - w) * py + w * ry);
    out[3 * i + 2] = float((1 - w) * pz + w * rz);
  }
  return out;
}

// The subject's colour at a canonical point: smooth, a few cycles over the limb.
void pattern(double x, double y, double z, uint8_t rgb[3]) {
  const double r = 0.5 + 0.35 * std::sin(9.0 * y + 1.0);
  const double g = 0.5 + 0.3 * std::cos(12.0 * x + 5.0 * y);
  const double b = 0.5 + 0.3 * std::sin(12.0 * (z - 0.5 * y));
  const double v[3] = {r, g, b};
  for (int k = 0; k < 3; ++k) rgb[k] = uint8_t(std::lround(255.0 * v[k]));
}

// The scan of a pose: the posed avatar mesh with every edge split at its middle (posed and
// canonical midpoints alike), coloured by the pattern at the canonical points.
geometry::TriangleMesh scan(const Limb& l, const std::vector<float>& posed) {
  geometry::TriangleMesh m;
  std::vector<float> canon = l.x;
  m.positions = posed;
  std::map<std::pair<uint32_t, uint32_t>, uint32_t> mid;
  auto middle = [&](uint32_t a, uint32_t b) {
    const auto key = std::minmax(a, b);
    auto it = mid.find(key);
    if (it != mid.end()) return it->second;
    const uint32_t id = uint32_t(m.positions.size() / 3);
    for (int k = 0; k < 3; ++k) {
      m.positions.push_back(0.5f * (posed[3 * a + k] + posed[3 * b + k]));
      canon.push_back(0.5f * (l.x[3 * a + k] + l.x[3 * b + k]));
    }
    mid[key] = id;
    return id;
  };
  for (size_t t = 0; t < l.tris.size() / 3; ++t) {
    const uint32_t a = l.tris[3 * t], b = l.tris[3 * t + 1], c = l.tris[3 * t + 2];
    const uint32_t ab = middle(a, b), bc = middle(b, c), ca = middle(c, a);
    m.triangles.insert(m.triangles.end(), {a, ab, ca, ab, b, bc, ca, bc, c, ab, bc, ca});
  }
  for (size_t i = 0; i < canon.size() / 3; ++i) {
    uint8_t rgb[3];
    pattern(canon[3 * i], canon[3 * i + 1], canon[3 * i + 2], rgb);
    m.colors.insert(m.colors.end(), rgb, rgb + 3);
  }
  return m;
}

std::vector<render::Camera> held_out_views(int resolution, double half_window) {
  render::TurntableOptions o;
  o.views = 8;
  o.width = o.height = resolution;
  o.projection = render::Projection::Orthographic;
  o.half_window = half_window;
  o.distance = 12.0;
  const auto all = render::turntable(Eigen::Vector3d::Zero(), o);
  return {all[1], all[3], all[5], all[7]};  // 45°, 135°, 225°, 315°
}

}  // namespace

TEST(TextureFit, ColourMlpReaches30DbOnHeldOutViewsOfHeldOutPoses) {
  auto& ctx = test::context();
  // Defaults sized for CI (~6 s of CPU on 2 cores); FIT_RES / FIT_STEPS / FIT_RINGS (and FIT_VGG, a VGG16
  // weights file) override them for measurements (docs/performance.md). One step (FIT_STEPS=1) gives ~14 dB:
  // the bound has teeth.
  auto knob = [](const char* name, int value) {
    return std::getenv(name) ? std::atoi(std::getenv(name)) : value;
  };
  const int kResolution = knob("FIT_RES", 56), kSteps = knob("FIT_STEPS", 100),
            kRings = knob("FIT_RINGS", 20);
  const Limb limb = make_limb(kRings, kRings + 4);
  const double half_window = 0.85;
  const float lo[3] = {-0.3f, -0.75f, -0.3f}, hi[3] = {0.3f, 0.75f, 0.3f};
  const auto train_views = render::texture_views(lo, hi, kResolution, half_window);

  std::vector<render::TextureFrame> frames;
  const double train_angles[] = {0.0, 0.6, 1.2};
  for (double a : train_angles) {
    render::TextureFrame f;
    f.positions = pose(limb.x, a);
    f.cameras = train_views;
    f.images = render::render_scan(ctx, scan(limb, f.positions), train_views).images;
    f.name = "bend " + std::to_string(a);
    frames.push_back(std::move(f));
  }

  render::ColourField field(
      ctx, render::ColourField::load_config(CTRLAVATAR_SOURCE_DIR "/nn/configs/colour.json"));
  field.initialize(ctx, 42);
  render::TextureStepOptions options;
  if (std::getenv("FIT_VGG")) options.vgg_weights = std::getenv("FIT_VGG");  // timing the perceptual term
  render::TextureStep step(ctx, field, limb.x, limb.n, limb.tris, options);
  std::printf("%s\n", step.perceptual_message().c_str());
  render::TextureTimings sum;
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < kSteps; ++i) {
    const auto t = step.step(ctx, frames[size_t(i) % frames.size()]);
    sum.upload += t.ms.upload, sum.field_forward += t.ms.field_forward, sum.raster += t.ms.raster;
    sum.loss += t.ms.loss, sum.raster_backward += t.ms.raster_backward,
        sum.field_backward += t.ms.field_backward;
    sum.adam += t.ms.adam;
    if (i % 25 == 0 || i + 1 == kSteps)
      std::printf("step %d loss %.4f (L1 %.4f, SSIM %.4f)\n", i, t.total, t.l1, t.ssim);
  }
  const double train_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf(
      "%d steps, %zu vertices, %d px: %.2f s; ms/step: upload %.2f field %.2f raster %.2f loss %.2f "
      "raster-backward %.2f field-backward %.2f adam %.2f\n",
      kSteps, limb.x.size() / 3, kResolution, train_s, sum.upload / kSteps, sum.field_forward / kSteps,
      sum.raster / kSteps, sum.loss / kSteps, sum.raster_backward / kSteps, sum.field_backward / kSteps,
      sum.adam / kSteps);

  // Held out: poses between and beyond the training bends, views at 45° to the training ones.
  const auto& colours = field.forward(ctx);  // the field evaluated once: pose-free vertex colours
  render::RasterMesh avatar;
  avatar.triangles = limb.tris;
  avatar.channels = 3;
  avatar.attributes = colours.download(ctx.queue());
  const auto eval_views = held_out_views(kResolution, half_window);
  for (double a : {0.3, 0.9, -0.4}) {
    avatar.positions = pose(limb.x, a);
    render::Rasterizer raster(ctx);
    raster.set_mesh(avatar);
    const auto ours = raster.render(eval_views, {1, 1, 1});
    const auto truth = render::render_scan(ctx, scan(limb, avatar.positions), eval_views);
    const auto m = render::appearance_metrics(ctx, eval_views, ours.image, ours.ids, truth.images, truth.ids);
    std::printf("held-out bend %.1f: PSNR %.2f dB, SSIM %.4f (views:", a, m.psnr, m.ssim);
    for (const auto& v : m.views) std::printf(" %s %.2f", v.view.c_str(), v.psnr);
    std::printf(")\n");
    EXPECT_GE(m.psnr, 30.0) << "bend " << a;
    for (const auto& v : m.views) EXPECT_GE(v.psnr, 28.0) << "bend " << a << " view " << v.view;
  }
}
