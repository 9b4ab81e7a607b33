// The preview renderer: silhouettes of the MakeHuman body and CesiumMan, orientation, the PNG.
#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>

#include "geometry/body/gltf_skin.hpp"
#include "geometry/body/kinematics.hpp"
#include "render/preview.hpp"
#include "tests/support/fixtures.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

bool covered(const PreviewImage& img, int x, int y) {
  return img.at(x, y, 0) != 255 || img.at(x, y, 1) != 255 || img.at(x, y, 2) != 255;
}

struct Box {
  int x0 = 1 << 30, x1 = -1, y0 = 1 << 30, y1 = -1;
  size_t pixels = 0;
};
Box silhouette(const PreviewImage& img, int from, int to) {
  Box b;
  for (int y = 0; y < img.height; ++y)
    for (int x = from; x < to; ++x)
      if (covered(img, x, y)) {
        b.x0 = std::min(b.x0, x), b.x1 = std::max(b.x1, x), b.y0 = std::min(b.y0, y),
        b.y1 = std::max(b.y1, y);
        ++b.pixels;
      }
  return b;
}

}  // namespace

TEST(Preview, MakeHumanFrontAndSide) {
  REQUIRE_SHARED("bodies/makehuman-cc0.glb");
  const GltfSkinnedModel g = load_gltf_skin(test::shared_data("bodies/makehuman-cc0.glb"));
  const PreviewImage img =
      render_preview(g.body.template_vertices, g.body.triangles, g.body.up, g.body.part_labels);
  ASSERT_EQ(img.width, 800);
  ASSERT_EQ(img.height, 600);
  const Box front = silhouette(img, 0, 400), side = silhouette(img, 400, 800);
  // 1.666 m tall drawn at 0.9 × 600 / 1.666 px/m: 540 rows in both views.
  EXPECT_NEAR(front.y1 - front.y0 + 1, 540, 3);
  EXPECT_NEAR(side.y1 - side.y0 + 1, 540, 3);
  // Front: 0.99 m of A-pose span; side: 0.42 m deep.
  EXPECT_NEAR(front.x1 - front.x0 + 1, 0.992 * 324, 6);
  EXPECT_NEAR(side.x1 - side.x0 + 1, 0.423 * 324, 6);
  EXPECT_GT(front.pixels, 40000u);
  // The front view is left-right symmetric (the mesh is).
  size_t both = 0, either = 0;
  const int mid = (front.x0 + front.x1 + 1) / 2;
  for (int y = 0; y < img.height; ++y)
    for (int dx = 0; dx < 200; ++dx) {
      const bool a = mid + dx < 400 && covered(img, mid + dx, y),
                 b = mid - 1 - dx >= 0 && covered(img, mid - 1 - dx, y);
      both += a && b;
      either += a || b;
    }
  EXPECT_GT(static_cast<double>(both) / static_cast<double>(either), 0.95);
  // Seen from the front the body's left hand (+X, tinted blue) is on the image's right, the
  // face is at the top.
  size_t blue_right = 0, blue_left = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < 400; ++x)
      if (img.at(x, y, 2) > img.at(x, y, 0) + 30) (x > mid ? blue_right : blue_left)++;
  EXPECT_GT(blue_right, 500u);
  EXPECT_EQ(blue_left, 0u);
  EXPECT_TRUE(covered(img, mid, front.y0 + 5));  // the top of the head, centred
}

TEST(Preview, CesiumManStandsUpAndPngRoundTrips) {
  REQUIRE_SHARED("assets/CesiumMan.glb");
  const GltfSkinnedModel g = load_gltf_skin(test::shared_data("assets/CesiumMan.glb"));
  const SkeletonAnimation& anim = g.animations.at(0);
  const PosedBody posed = pose_body(g.body, anim.sample(g.body, 0.5));
  PreviewOptions opt;
  opt.width = 320;
  opt.height = 240;
  // Drawn in its glTF scene frame (the mesh node turns the Z-up model to Y-up, facing +Z): seen
  // from the front it is narrow, from the side its stride is wide.
  const PreviewImage img = render_preview(g.body, posed.vertices, opt);
  const Box front = silhouette(img, 0, 160), side = silhouette(img, 160, 320);
  EXPECT_GT(front.y1 - front.y0, 2 * (front.x1 - front.x0));
  EXPECT_GT(side.x1 - side.x0, front.x1 - front.x0);
  EXPECT_NEAR(front.y1 - front.y0 + 1, 0.9 * 240, 3);

  const auto path = test::temp_dir("preview") / "cesium.png";
  write_png(img, path);
  auto in = OIIO::ImageInput::open(path.string());
  ASSERT_TRUE(in) << OIIO::geterror();
  ASSERT_EQ(in->spec().width, 320);
  ASSERT_EQ(in->spec().height, 240);
  ASSERT_EQ(in->spec().nchannels, 3);
  std::vector<uint8_t> back(img.rgb.size());
  ASSERT_TRUE(in->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, back.data()));
  EXPECT_EQ(back, img.rgb);
  EXPECT_THROW(write_png(img, "/nonexistent-dir/x.png"), std::runtime_error);
}

TEST(Preview, EmptyAndBadInput) {
  const PreviewImage blank = render_preview(Vertices(0, 3), Triangles(0, 3), UpAxis::Y);
  EXPECT_TRUE(std::all_of(blank.rgb.begin(), blank.rgb.end(), [](uint8_t c) { return c == 255; }));
  Vertices v(3, 3);
  v << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  Triangles t(1, 3);
  t << 0, 1, 2;
  EXPECT_THROW(render_preview(v, t, UpAxis::Y, std::vector<BodyPart>(2)), std::invalid_argument);
  PreviewOptions tiny;
  tiny.width = 1;
  EXPECT_THROW(render_preview(v, t, UpAxis::Y, {}, tiny), std::invalid_argument);
}
