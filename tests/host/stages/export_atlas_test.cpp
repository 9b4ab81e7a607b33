// The exported glb's baked texture atlas (host/stages/export.hpp add_texture_atlas,
// geometry/mesh/texture_atlas.hpp): rendering the textured mesh with our rasterizer at the full,
// half and quarter texture size (mip levels 1, 2 by 2×2 box filtering) matches the vertex-colour
// render per pixel (no bleed from neighbouring cells; a 1-texel padding does bleed at level 2); the
// corner split keeps playback vs runtime; the glb round-trips with TEXCOORD_0, a material and the PNG.
#include <tiny_gltf.h>

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "geometry/mesh/texture_atlas.hpp"
#include "host/stages/export.hpp"
#include "render/camera.hpp"
#include "render/rasterizer.hpp"
#include "tests/host/stages/export_fixture.hpp"
#include "tests/support/fixtures.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

double srgb_to_linear(double c) { return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4); }

// A flat 8 × 8-quad grid in z = 0 (128 faces) with random linear vertex colours: neighbouring
// atlas cells hold unrelated colours, so any bleed shows.
BodyExport grid_export() {
  BodyExport b;
  SkinnedMeshExport& e = b.glb;
  const int n = 8;
  e.vertices.resize((n + 1) * (n + 1), 3);
  for (int y = 0; y <= n; ++y)
    for (int x = 0; x <= n; ++x)
      e.vertices.row(y * (n + 1) + x) << x / double(n) - 0.5, y / double(n) - 0.5, 0.0;
  e.triangles.resize(2 * n * n, 3);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      const int a = y * (n + 1) + x, q = 2 * (y * n + x);
      e.triangles.row(q) << a, a + 1, a + n + 2;
      e.triangles.row(q + 1) << a, a + n + 2, a + n + 1;
    }
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  e.colours.resize(e.vertices.rows(), 3);
  for (Eigen::Index i = 0; i < e.colours.size(); ++i) e.colours.data()[i] = u(rng);
  e.skin_joints = JointIndices4::Zero(e.vertices.rows(), 4);
  e.skin_weights = JointWeights4::Zero(e.vertices.rows(), 4);
  e.skin_weights.col(0).setOnes();
  return b;
}

// Mip level `level` of the sRGB atlas as linear floats (2×2 box filter per level, in linear).
render::RasterTexture mip_level(const RgbImage& image, int level) {
  render::RasterTexture t;
  t.width = image.width;
  t.height = image.height;
  t.channels = 3;
  t.texels.resize(image.rgb.size());
  for (size_t i = 0; i < image.rgb.size(); ++i)
    t.texels[i] = static_cast<float>(srgb_to_linear(image.rgb[i] / 255.0));
  for (int l = 0; l < level; ++l) {
    render::RasterTexture h;
    h.width = t.width / 2;
    h.height = t.height / 2;
    h.channels = 3;
    h.texels.resize(static_cast<size_t>(h.width * h.height * 3));
    for (int y = 0; y < h.height; ++y)
      for (int x = 0; x < h.width; ++x)
        for (int c = 0; c < 3; ++c) {
          float s = 0;
          for (int dy = 0; dy < 2; ++dy)
            for (int dx = 0; dx < 2; ++dx)
              s += t.texels[static_cast<size_t>(((2 * y + dy) * t.width + 2 * x + dx) * 3 + c)];
          h.texels[static_cast<size_t>((y * h.width + x) * 3 + c)] = s / 4;
        }
    t = std::move(h);
  }
  return t;
}

struct RenderError {
  double mean = 0, max = 0;
  size_t pixels = 0;
};

// The split mesh rendered with its vertex colours vs with the texture at `level` (rasterizer UVs:
// v_r = 1 − v_glTF), over the covered pixels.
RenderError textured_vs_vertex_colours(const SkinnedMeshExport& e, const Eigen::MatrixXd& colours,
                                       const Eigen::MatrixXd& uvs, const RgbImage& atlas, int level) {
  render::RasterMesh m;
  for (Eigen::Index v = 0; v < e.vertices.rows(); ++v)
    for (int k = 0; k < 3; ++k) m.positions.push_back(static_cast<float>(e.vertices(v, k)));
  for (Eigen::Index i = 0; i < e.triangles.size(); ++i)
    m.triangles.push_back(static_cast<uint32_t>(e.triangles.data()[i]));
  m.channels = 3;
  for (Eigen::Index v = 0; v < colours.rows(); ++v)
    for (int k = 0; k < 3; ++k) m.attributes.push_back(static_cast<float>(colours(v, k)));
  for (Eigen::Index v = 0; v < uvs.rows(); ++v) {
    m.uvs.push_back(static_cast<float>(uvs(v, 0)));
    m.uvs.push_back(static_cast<float>(1.0 - uvs(v, 1)));
  }
  const auto cam =
      render::orthographic_camera(192, 192, 0.55, Eigen::Vector3d(0, 0, 2), Eigen::Vector3d::Zero());
  const render::RasterImages im =
      render::rasterize_host(m, mip_level(atlas, level), {cam}, std::vector<float>(6, 0.0f));
  RenderError r;
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x) {
      const size_t p = im.pixel(0, x, y);
      if (im.ids[p] < 0) continue;
      for (int c = 0; c < 3; ++c) {
        const double d =
            std::abs(im.image[p * 6 + static_cast<size_t>(c)] - im.image[p * 6 + 3 + static_cast<size_t>(c)]);
        r.max = std::max(r.max, d);
        r.mean += d;
      }
      ++r.pixels;
    }
  r.mean /= 3.0 * static_cast<double>(std::max<size_t>(r.pixels, 1));
  return r;
}

}  // namespace

TEST(ExportAtlas, TexturedRenderMatchesVertexColoursAtFullHalfAndQuarterSize) {
  BodyExport b = grid_export();
  const Eigen::MatrixXd original = b.glb.colours;
  add_texture_atlas(b, 512);
  const SkinnedMeshExport& e = b.glb;
  EXPECT_EQ(e.vertex_count(), 3u * 128u);
  EXPECT_EQ(b.report.atlas_size, 512);
  EXPECT_EQ(b.report.atlas_cell % 8, 0);
  // The atlas is the base colour alone: no COLOR_0 to multiply it (glTF would square the colours).
  EXPECT_EQ(e.colours.rows(), 0);
  // The split vertex 3f + k is corner k of face f: its colour is that corner's original colour.
  Eigen::MatrixXd split(3 * 128, 3);
  for (Eigen::Index f = 0; f < 128; ++f)
    for (int k = 0; k < 3; ++k) split.row(3 * f + k) = original.row(grid_export().glb.triangles(f, k));
  for (int level = 0; level <= 2; ++level) {
    const RenderError r = textured_vs_vertex_colours(e, split, e.uvs, e.base_colour, level);
    std::cout << "level " << level << ": mean " << r.mean << ", max " << r.max << " over " << r.pixels
              << " pixels\n";
    // The residual: 8-bit sRGB rounding, and at levels 1–2 the box filter across the kink where the
    // clamped barycentrics stop following the face's colour gradient (random colours change by up
    // to 1 across a face of 24 texels); a neighbour's colour would be off by up to 1.
    const double max_tolerance[3] = {0.03, 0.05, 0.1};
    EXPECT_GT(r.pixels, 25000u);
    EXPECT_LT(r.mean, 0.005) << "level " << level;
    EXPECT_LT(r.max, max_tolerance[level]) << "level " << level;
  }
  // The check can fail: the same faces with a 1-texel padding bleed at the quarter size.
  BodyExport thin = grid_export();
  const TextureAtlasLayout l1 = face_atlas_layout(128, 512, 1);
  RgbImage img;
  img.width = img.height = 512;
  img.rgb = bake_face_atlas(l1, [&](size_t f, const Eigen::Vector3d& w) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k)
      c += w[k] * original.row(thin.glb.triangles(static_cast<Eigen::Index>(f), k)).transpose();
    for (int k = 0; k < 3; ++k)
      c[k] = c[k] <= 0.0031308 ? 12.92 * c[k] : 1.055 * std::pow(c[k], 1 / 2.4) - 0.055;
    return c;
  });
  Eigen::MatrixXd uv1(3 * 128, 2);
  for (size_t f = 0; f < 128; ++f)
    for (int k = 0; k < 3; ++k) uv1.row(static_cast<Eigen::Index>(3 * f) + k) = l1.uv(f, k).transpose();
  const RenderError bleed = textured_vs_vertex_colours(e, split, uv1, img, 2);
  std::cout << "padding 1, level 2: mean " << bleed.mean << ", max " << bleed.max << '\n';
  EXPECT_GT(bleed.max, 0.2);
}

TEST(ExportAtlas, LayoutRefusesAtlasesTooSmall) {
  EXPECT_THROW(face_atlas_layout(20000, 512), std::invalid_argument);
  EXPECT_EQ(face_atlas_layout(100, 512).cell, 48);
  EXPECT_EQ(face_atlas_auto_size(20000), 8192);
  EXPECT_EQ(face_atlas_auto_size(100), 512);
}

TEST(ExportAtlas, SplitExportPlaysBackAndRoundTripsWithItsTexture) {
  ExportRequest r;
  r.body = "builtin";
  r.max_vertices = 600;
  r.motion = test::write_export_motion(test::temp_dir("atlas-motion"), 12);
  r.atlas = true;
  BodyExport b = prepare_body_export(r);
  const ExportReport& rep = b.report;
  ASSERT_EQ(rep.atlas_vertices, 3 * static_cast<size_t>(b.glb.triangles.rows()));
  EXPECT_EQ(rep.vertices, rep.atlas_vertices);
  EXPECT_GT(rep.atlas_size, 0);
  std::cout << rep.summary << '\n';
  // Playback of the split vertices vs the split runtime: the chosen level's error, unchanged.
  double worst = 0, sum = 0;
  size_t count = 0;
  for (size_t f = 0; f < rep.frames; ++f) {
    const Eigen::VectorXd d = (pose_gltf_like(b.glb, f) - b.runtime[f]).rowwise().norm();
    worst = std::max(worst, d.maxCoeff());
    sum += d.sum();
    count += static_cast<size_t>(d.size());
  }
  EXPECT_NEAR(worst, rep.levels[rep.chosen].posed_max, 1e-9);
  EXPECT_LE(worst, 5e-3);
  EXPECT_LE(sum / static_cast<double>(count), 1e-3);

  const auto path = test::temp_dir("atlas-glb") / "atlas.glb";
  write_glb(path, b.glb);
  tinygltf::Model m;
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&m, &err, &warn, path.string())) << err;
  ASSERT_EQ(m.meshes.size(), 1u);
  const auto& prim = m.meshes[0].primitives[0];
  ASSERT_TRUE(prim.attributes.count("TEXCOORD_0"));
  EXPECT_EQ(prim.attributes.count("COLOR_0"), 0u) << "COLOR_0 would multiply the base colour texture";
  EXPECT_EQ(m.accessors[static_cast<size_t>(prim.attributes.at("TEXCOORD_0"))].count, b.glb.vertex_count());
  ASSERT_EQ(prim.material, 0);
  ASSERT_EQ(m.materials.size(), 1u);
  EXPECT_EQ(m.materials[0].pbrMetallicRoughness.baseColorTexture.index, 0);
  ASSERT_EQ(m.images.size(), 1u);
  EXPECT_EQ(m.images[0].mimeType, "image/png");
  EXPECT_GE(m.images[0].bufferView, 0);
  // tinygltf decodes the embedded PNG (stb_image): the baked pixels, bit for bit.
  EXPECT_EQ(m.images[0].width, b.glb.base_colour.width);
  const int nc = m.images[0].component;
  ASSERT_TRUE(nc == 3 || nc == 4);
  std::vector<uint8_t> rgb;
  for (size_t i = 0; i < m.images[0].image.size(); ++i)
    if (static_cast<int>(i % static_cast<size_t>(nc)) < 3) rgb.push_back(m.images[0].image[i]);
  EXPECT_EQ(rgb, b.glb.base_colour.rgb);
  // And our own reader decodes the same bytes.
  const auto& view = m.bufferViews[static_cast<size_t>(m.images[0].bufferView)];
  const std::vector<uint8_t> png(
      m.buffers[0].data.begin() + static_cast<std::ptrdiff_t>(view.byteOffset),
      m.buffers[0].data.begin() + static_cast<std::ptrdiff_t>(view.byteOffset + view.byteLength));
  EXPECT_EQ(decode_image(png, "atlas.png").rgb, b.glb.base_colour.rgb);
}
