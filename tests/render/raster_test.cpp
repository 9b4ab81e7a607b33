// The device rasterizer against analytic answers (disk area, shared edges covered once, the
// ray-plane intersection, clipping at the near plane), against the host rasterizer for whole
// images, gradients against central finite differences of a float64 whole-image loss (and a
// mutated backward that the check catches), determinism (reruns, triangle order, 1 vs 2 PoCL
// threads), 10^6 triangles in one tile, and degenerate / off-screen / behind-camera triangles.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "render/raster_inputs.hpp"
#include "tests/render/raster_scenes.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::render;
using Eigen::Vector3d;

namespace {

// Orthographic, 1 pixel per metre, pixel (i, j) at world (i, j): exact coordinates for tie tests.
Camera pixel_camera(int w, int h) {
  Camera c;
  c.name = "pixels";
  c.projection = Projection::Orthographic;
  c.width = w, c.height = h;
  c.fx = c.fy = 1.0, c.cx = c.cy = 0.0;
  c.t = Vector3d(0, 0, 5);
  c.near = 0.0;
  return c;
}

RasterMesh mesh_of(const std::vector<float>& positions, const std::vector<uint32_t>& triangles, int C = 0) {
  RasterMesh m;
  m.positions = positions;
  m.triangles = triangles;
  m.channels = C;
  m.attributes.assign(m.vertex_count() * C, 0.5f);
  return m;
}

std::vector<int> coverage(Rasterizer& r, const RasterMesh& m, const Camera& cam) {
  r.set_mesh(m);
  const auto img = r.render({cam}, std::vector<float>(m.channels, 0.0f));
  std::vector<int> cov(img.ids.size());
  for (size_t i = 0; i < cov.size(); ++i) cov[i] = img.ids[i] >= 0;
  return cov;
}

// One triangle of `m` alone.
RasterMesh only(const RasterMesh& m, size_t t) {
  RasterMesh s = m;
  s.triangles.assign(m.triangles.begin() + 3 * t, m.triangles.begin() + 3 * t + 3);
  return s;
}

}  // namespace

TEST(Rasterizer, DiskCoversPiRSquaredAndEachPixelOnce) {
  Rasterizer r(test::context());
  r.poison_outputs = true;
  const int W = 131, H = 117, N = 96;
  for (const auto& centre : {Eigen::Vector2d(60.3, 55.7), Eigen::Vector2d(64.0, 58.0)}) {
    const double R = 41.5;
    std::vector<float> p = {static_cast<float>(centre.x()), static_cast<float>(centre.y()), 0.0f};
    std::vector<uint32_t> tri;
    for (int k = 0; k < N; ++k) {
      const double a = 2 * M_PI * k / N;
      p.insert(p.end(), {static_cast<float>(centre.x() + R * std::cos(a)),
                         static_cast<float>(centre.y() + R * std::sin(a)), 0.0f});
      tri.insert(tri.end(), {0u, 1u + k, 1u + (k + 1) % N});
    }
    const RasterMesh m = mesh_of(p, tri);
    const auto all = coverage(r, m, pixel_camera(W, H));
    const double covered = std::accumulate(all.begin(), all.end(), 0.0);
    // The pixel count of a convex region differs from its area by less than its perimeter times
    // sqrt(2)/2 (only pixels whose centres lie that close to the boundary can be misjudged).
    const double polygon = 0.5 * N * R * R * std::sin(2 * M_PI / N);
    EXPECT_LE(std::abs(covered - M_PI * R * R), 2 * M_PI * R * std::sqrt(0.5) + (M_PI * R * R - polygon));
    EXPECT_LE(std::abs(covered - polygon), 2 * M_PI * R * std::sqrt(0.5));
    // Each triangle alone: the counts add up to the union, pixel by pixel (no gaps, no overlaps
    // along the 96 shared spokes, nor at the centre vertex).
    std::vector<int> sum(all.size(), 0);
    for (int k = 0; k < N; ++k) {
      const auto one = coverage(r, only(m, k), pixel_camera(W, H));
      for (size_t i = 0; i < sum.size(); ++i) sum[i] += one[i];
    }
    for (size_t i = 0; i < sum.size(); ++i)
      EXPECT_EQ(sum[i], all[i]) << "centre " << centre.transpose() << " pixel " << i % W << "," << i / W;
  }
}

TEST(Rasterizer, EdgeThroughPixelCentresIsCoveredOnceTopLeftRule) {
  Rasterizer r(test::context());
  // A square [2, 40]^2 split along its diagonal: pixel centres lie exactly on all five edges.
  const RasterMesh m = mesh_of({2, 2, 0, 40, 2, 0, 40, 40, 0, 2, 40, 0}, {0, 1, 2, 0, 2, 3});
  const Camera cam = pixel_camera(48, 44);
  const auto a = coverage(r, only(m, 0), cam), b = coverage(r, only(m, 1), cam), both = coverage(r, m, cam);
  size_t na = 0, nb = 0, overlap = 0, diagonal = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    na += a[i], nb += b[i], overlap += a[i] && b[i];
    EXPECT_EQ(a[i] + b[i], both[i]) << i;
  }
  for (int k = 2; k <= 40; ++k) diagonal += a[k * 48 + k] + b[k * 48 + k];
  EXPECT_EQ(overlap, 0u);
  // Top-left (y down): of the square's 39 x 39 centres, the left column and the top row are
  // kept, the right column and the bottom row are not.
  EXPECT_EQ(na + nb, 38u * 38u);
  EXPECT_EQ(both[20 * 48 + 2], 1);   // left edge
  EXPECT_EQ(both[20 * 48 + 40], 0);  // right edge
  EXPECT_EQ(both[2 * 48 + 20], 1);   // top edge
  EXPECT_EQ(both[40 * 48 + 20], 0);  // bottom edge
  // The diagonal's pixel centres go to exactly one of the two (except the excluded corner).
  EXPECT_EQ(diagonal, 38u);
  // The same pair seen in perspective from an oblique camera: still no overlap, no gap.
  const Camera persp = perspective_camera(97, 89, 60.0, Vector3d(21, 18, 35), Vector3d(21, 21, 0));
  const auto pa = coverage(r, only(m, 0), persp), pb = coverage(r, only(m, 1), persp),
             pboth = coverage(r, m, persp);
  size_t n = 0;
  for (size_t i = 0; i < pa.size(); ++i) {
    EXPECT_EQ(pa[i] + pb[i], pboth[i]) << i;
    n += pboth[i];
  }
  EXPECT_GT(n, 1000u);
}

namespace {

// Checks every covered pixel of a one-triangle render against the double ray-triangle
// intersection (Möller-Trumbore), restricted to depth >= near: the interpolated channels are the
// world position there, depth is its camera z; coverage matches except within 1e-4 of an edge.
void expect_ray_plane(const RasterImages& img, const Camera& cam, const Vector3d v[3], size_t* covered) {
  *covered = 0;
  size_t mismatched = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      Vector3d o, d;
      cam.ray(x, y, o, d);
      const Vector3d e1 = v[1] - v[0], e2 = v[2] - v[0], pv = d.cross(e2);
      const double det = e1.dot(pv);
      const Vector3d tv = o - v[0], qv = tv.cross(e1);
      const double b1 = tv.dot(pv) / det, b2 = d.dot(qv) / det, t = e2.dot(qv) / det;
      const Vector3d hit = o + t * d;
      const double z = cam.to_camera(hit).z();
      const bool inside = b1 >= 0 && b2 >= 0 && b1 + b2 <= 1 && z >= cam.near &&
                          (cam.projection == Projection::Orthographic || t > 0);
      const double margin =
          std::min({std::abs(b1), std::abs(b2), std::abs(1 - b1 - b2), std::abs(z - cam.near)});
      const size_t p = img.pixel(0, x, y);
      const bool got = img.ids[p] == 0;
      if (got != inside) {
        if (margin > 1e-4) ++mismatched;
        continue;
      }
      if (!got) continue;
      ++*covered;
      for (int k = 0; k < 3; ++k)
        EXPECT_NEAR(img.image[3 * p + k], hit(k), 2e-5 * (1 + hit.norm())) << x << "," << y;
      EXPECT_NEAR(img.depth[p], z, 2e-5 * (1 + std::abs(z)));
      EXPECT_NEAR(img.barys[2 * p], b1, 1e-4);
      EXPECT_NEAR(img.barys[2 * p + 1], b2, 1e-4);
    }
  EXPECT_EQ(mismatched, 0u);
}

}  // namespace

TEST(Rasterizer, PerspectiveAttributesAreTheRayPlaneIntersection) {
  Rasterizer r(test::context());
  r.poison_outputs = true;
  // A tilted triangle well in front of the camera, and one that crosses the near plane (its third
  // vertex is behind the camera): the clipped part is the part with z >= near.
  const Camera cam = perspective_camera(101, 87, 55.0, Vector3d(0.2, 0.3, 2.2), Vector3d(0, 0, 0));
  Camera close = perspective_camera(101, 87, 75.0, Vector3d(0.1, 0.0, 1.0), Vector3d(0, 0, 0));
  close.near = 0.2;
  const Vector3d tri_a[3] = {Vector3d(-0.7, -0.5, -0.3), Vector3d(0.8, -0.4, 0.2), Vector3d(-0.1, 0.7, -0.6)};
  const Vector3d tri_b[3] = {Vector3d(-0.6, -0.5, -0.2), Vector3d(0.6, -0.3, 0.0), Vector3d(0.1, 0.2, 1.9)};
  for (const auto& [cam_k, tri] : {std::pair{cam, tri_a}, std::pair{close, tri_b}}) {
    RasterMesh m;
    m.channels = 3;
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k) {
        m.positions.push_back(static_cast<float>(tri[i](k)));
        m.attributes.push_back(static_cast<float>(tri[i](k)));  // the attribute is the world position
      }
    m.triangles = {0, 1, 2};
    r.set_mesh(m);
    const auto img = r.render({cam_k}, {9.0f, 9.0f, 9.0f});
    size_t covered = 0;
    expect_ray_plane(img, cam_k, tri, &covered);
    EXPECT_GT(covered, 500u);
    for (size_t p = 0; p < img.ids.size(); ++p)
      if (img.ids[p] < 0) {
        EXPECT_EQ(img.image[3 * p], 9.0f);  // the background colour
      }
  }
  // The near-plane case really clips: some rays meet the triangle's plane in front of the camera
  // at z < near, and the triangle has a vertex behind the camera.
  EXPECT_LT(close.to_camera(tri_b[2]).z(), 0.0);
}

TEST(Rasterizer, WholeImagesMatchTheHostRasterizer) {
  Rasterizer r(test::context());
  r.poison_outputs = true;
  const RasterMesh m = test::random_soup(2500, 3, 5, 0.12f);
  const RasterTexture tex = test::random_texture(23, 17, 2, 6);
  const auto cams = test::mixed_cameras(77, 61);
  const std::vector<float> bg = {1.0f, 1.0f, 1.0f, 0.25f, 0.5f};
  r.set_mesh(m);
  r.set_texture(tex);
  const auto dev = r.render(cams, bg);
  const auto host = rasterize_host(m, tex, cams, bg);
  ASSERT_EQ(dev.ids.size(), host.ids.size());
  EXPECT_EQ(dev.ids, host.ids);  // coverage and visibility identical
  size_t covered = 0, bad = 0;
  for (size_t p = 0; p < dev.ids.size(); ++p) {
    covered += dev.ids[p] >= 0;
    for (int k = 0; k < 5; ++k) bad += !(std::abs(dev.image[5 * p + k] - host.image[5 * p + k]) <= 1e-5f);
    if (dev.ids[p] >= 0)
      bad += !(std::abs(dev.depth[p] - host.depth[p]) <= 1e-5f * (1 + std::abs(host.depth[p])));
  }
  EXPECT_EQ(bad, 0u);
  EXPECT_GT(covered, dev.ids.size() / 4);
  // Triangles from the near-clipped view made it in, and some pixels show the background.
  EXPECT_LT(covered, dev.ids.size());
  // The other visibility kernel (per pixel on GPUs, per tile on CPUs) gives the same bits.
  r.per_pixel_kernel = !r.per_pixel_kernel;
  const auto other = r.render(cams, bg);
  EXPECT_EQ(other.ids, dev.ids);
  EXPECT_EQ(test::fnv(other.image, test::fnv(other.barys, test::fnv(other.depth))),
            test::fnv(dev.image, test::fnv(dev.barys, test::fnv(dev.depth))));
}

TEST(Rasterizer, SameBitsOnRerunsAndInAnyTriangleOrder) {
  Rasterizer r(test::context());
  RasterMesh m = test::random_soup(1500, 2, 7, 0.15f);
  const RasterTexture tex = test::random_texture(19, 21, 3, 8);
  const auto cams = test::mixed_cameras(65, 71);
  const std::vector<float> bg = {0, 0, 1, 1, 1};
  r.set_mesh(m);
  r.set_texture(tex);
  const auto a = r.render(cams, bg);
  std::vector<float> g = test::random_floats(a.image.size(), 3);
  const auto ga = r.backward(g);
  const auto b = r.render(cams, bg);
  const auto gb = r.backward(g);
  EXPECT_EQ(test::fnv(a.image), test::fnv(b.image));
  EXPECT_EQ(a.ids, b.ids);
  EXPECT_EQ(test::fnv(a.barys, test::fnv(a.depth)), test::fnv(b.barys, test::fnv(b.depth)));
  EXPECT_EQ(test::fnv(ga.attributes), test::fnv(gb.attributes));
  EXPECT_EQ(test::fnv(ga.texture), test::fnv(gb.texture));
  // The device-resident path: the same bits without host copies in between.
  r.render_on_device(cams, bg);
  ocl::Buffer<float> gdev(test::context(), g, "test grad image");
  r.backward_on_device(gdev);
  EXPECT_EQ(test::fnv(r.image_buffer().download(test::context().queue())), test::fnv(a.image));
  EXPECT_EQ(test::fnv(r.grad_attributes_buffer().download(test::context().queue())),
            test::fnv(ga.attributes));
  EXPECT_EQ(test::fnv(r.grad_texture_buffer().download(test::context().queue())), test::fnv(ga.texture));
  // Reversed triangle order (depths differ almost surely): the same picture, ids renamed.
  RasterMesh rev = m;
  const size_t T = m.triangle_count();
  for (size_t t = 0; t < T; ++t)
    for (int i = 0; i < 3; ++i) rev.triangles[3 * t + i] = m.triangles[3 * (T - 1 - t) + i];
  r.set_mesh(rev);
  const auto c = r.render(cams, bg);
  EXPECT_EQ(test::fnv(a.image), test::fnv(c.image));
  for (size_t p = 0; p < a.ids.size(); ++p)
    ASSERT_EQ(a.ids[p] < 0 ? -1 : static_cast<int>(T) - 1 - a.ids[p], c.ids[p]) << p;
}

TEST(Rasterizer, DepthTiesGoToTheLowerTriangleId) {
  Rasterizer r(test::context());
  // The same triangle twice at the same depth, and a nearer copy behind them in the list.
  RasterMesh m = mesh_of({3, 3, 0, 20, 4, 0, 6, 18, 0, 3, 3, 0, 20, 4, 0, 6, 18, 0}, {3, 4, 5, 0, 1, 2});
  r.set_mesh(m);
  auto img = r.render({pixel_camera(24, 24)}, {});
  size_t n = 0;
  for (int id : img.ids) {
    n += id == 0;
    EXPECT_TRUE(id == -1 || id == 0);
  }
  EXPECT_GT(n, 50u);
  m.positions[2] = m.positions[5] = m.positions[8] = -0.5f;  // triangle 1 (vertices 0..2) now nearer
  r.set_mesh(m);
  img = r.render({pixel_camera(24, 24)}, {});
  for (int id : img.ids) EXPECT_TRUE(id == -1 || id == 1);
}

TEST(Rasterizer, AMillionTinyTrianglesInOneTileAreAllKept) {
  Rasterizer r(test::context());
  // 10^6 triangles of 0.6 px around the centres of the 8 x 8 pixels of tile (0, 0), each nearer
  // than the one before: every pixel shows the LAST triangle drawn over it, so a dropped entry shows.
  const size_t N = 1000000;
  RasterMesh m;
  m.positions.reserve(9 * N);
  for (size_t t = 0; t < N; ++t) {
    const float cx = static_cast<float>(t % 8), cy = static_cast<float>((t / 8) % 8);
    const float z = 2.0f - static_cast<float>(t) / 2097152.0f;  // 2 - t/2^21: distinct, exact
    m.positions.insert(m.positions.end(),
                       {cx - 0.3f, cy - 0.25f, z, cx + 0.3f, cy - 0.2f, z, cx, cy + 0.3f, z});
    m.triangles.insert(m.triangles.end(), {static_cast<uint32_t>(3 * t), static_cast<uint32_t>(3 * t + 1),
                                           static_cast<uint32_t>(3 * t + 2)});
  }
  r.set_mesh(m);
  const auto img = r.render({pixel_camera(16, 16)}, {});
  EXPECT_GE(r.last_list_entries(), N);
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 16; ++x) {
      const int id = img.ids[img.pixel(0, x, y)];
      if (x >= 8 || y >= 8) {
        EXPECT_EQ(id, -1);
        continue;
      }
      const int last = static_cast<int>(N - 64) +
                       ((static_cast<int>(N) + y * 8 + x) % 64 + 64 - static_cast<int>(N % 64)) % 64;
      EXPECT_EQ(id, last) << x << "," << y;
      EXPECT_EQ(static_cast<size_t>(id) % 64, static_cast<size_t>(y * 8 + x));
    }
}

TEST(Rasterizer, DegenerateOffscreenAndBehindTrianglesDrawNothing) {
  Rasterizer r(test::context());
  r.poison_outputs = true;
  const Camera cam = perspective_camera(64, 48, 60.0, Vector3d(0, 0, 2), Vector3d(0, 0, 0));
  RasterMesh m = mesh_of(
      {// 0: a collinear triangle, 1: a repeated vertex, 2: far off-screen,
       // 3: behind the camera, 4: an ordinary one (drawn), 5: edge-on to the camera.
       -0.5, -0.5, 0,   0,   0,    0,   0.5,  0.5, 0,    //
       0.2,  0.1,  0,   0.2, 0.1,  0,   -0.3, 0.4, 0,    //
       30,   30,   0,   31,  30,   0,   30,   31,  0,    //
       -0.5, -0.5, 3,   0.5, -0.5, 3,   0,    0.5, 3,    //
       -0.2, -0.2, 0.1, 0.3, -0.1, 0.1, 0,    0.3, 0.1,  //
       0,    -0.5, 0,   0,   0.5,  0,   0,    0,   1},
      {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17}, 1);
  r.set_mesh(m);
  const auto img = r.render({cam}, {0.0f});
  size_t drawn = 0;
  for (size_t p = 0; p < img.ids.size(); ++p) {
    EXPECT_TRUE(img.ids[p] == -1 || img.ids[p] == 4) << img.ids[p];
    drawn += img.ids[p] == 4;
    EXPECT_FALSE(std::isnan(img.image[p]));
  }
  EXPECT_GT(drawn, 20u);
  // No triangles, or every one culled: a plain background.
  r.set_mesh(mesh_of({30, 30, 0, 31, 30, 0, 30, 31, 0}, {0, 1, 2}, 1));
  const auto empty = r.render({cam}, {0.75f});
  for (size_t p = 0; p < empty.ids.size(); ++p) EXPECT_TRUE(empty.ids[p] == -1 && empty.image[p] == 0.75f);
  RasterMesh none;
  none.channels = 1;
  r.set_mesh(none);
  const auto blank = r.render({cam}, {0.5f});
  for (size_t p = 0; p < blank.ids.size(); ++p) EXPECT_TRUE(blank.ids[p] == -1 && blank.image[p] == 0.5f);
  EXPECT_TRUE(r.backward(std::vector<float>(blank.image.size(), 1.0f)).attributes.empty());
  // Bad input names the field.
  RasterMesh bad = m;
  bad.triangles[4] = 99;
  try {
    r.set_mesh(bad);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("triangles: triangle 1 uses vertex 99"), std::string::npos)
        << e.what();
  }
  bad = m;
  bad.positions[7] = NAN;
  EXPECT_THROW(r.set_mesh(bad), std::invalid_argument);
  r.set_mesh(m);
  EXPECT_THROW(r.render({cam}, {0.0f, 1.0f}), std::invalid_argument);  // background size
}

namespace {

// The whole-image loss L = sum_p,k w[p,k] image[p,k] in float64 from the render's ids and barycentrics
// (the rasterization is constant in the attributes and texels).
double image_loss(const RasterImages& img, const RasterMesh& m, const std::vector<double>& attr,
                  const RasterTexture& tex, const std::vector<double>& texels, const std::vector<float>& w) {
  const int C = m.channels, CT = tex.channels, CO = C + CT;
  double L = 0;
  for (size_t p = 0; p < img.ids.size(); ++p) {
    const int t = img.ids[p];
    if (t < 0) continue;
    const double b1 = img.barys[2 * p], b2 = img.barys[2 * p + 1], b[3] = {1 - b1 - b2, b1, b2};
    const uint32_t* v = &m.triangles[3 * static_cast<size_t>(t)];
    for (int k = 0; k < C; ++k)
      for (int i = 0; i < 3; ++i) L += w[p * CO + k] * b[i] * attr[v[i] * C + k];
    // The kernel's float taps (the sample position is constant too).
    const float fb1 = img.barys[2 * p], fb2 = img.barys[2 * p + 1], fb0 = 1.0f - fb1 - fb2;
    const float u = fb0 * m.uvs[2 * v[0]] + fb1 * m.uvs[2 * v[1]] + fb2 * m.uvs[2 * v[2]];
    const float vv = fb0 * m.uvs[2 * v[0] + 1] + fb1 * m.uvs[2 * v[1] + 1] + fb2 * m.uvs[2 * v[2] + 1];
    const float s = u * tex.width - 0.5f, tt = (1.0f - vv) * tex.height - 0.5f;
    const float fs = std::floor(s), ft = std::floor(tt);
    const double as = s - fs, at = tt - ft;
    const int x0 = std::clamp(static_cast<int>(fs), 0, tex.width - 1),
              x1 = std::clamp(static_cast<int>(fs) + 1, 0, tex.width - 1);
    const int y0 = std::clamp(static_cast<int>(ft), 0, tex.height - 1),
              y1 = std::clamp(static_cast<int>(ft) + 1, 0, tex.height - 1);
    const int idx[4] = {y0 * tex.width + x0, y0 * tex.width + x1, y1 * tex.width + x0, y1 * tex.width + x1};
    const double wt[4] = {(1 - as) * (1 - at), as * (1 - at), (1 - as) * at, as * at};
    for (int k = 0; k < CT; ++k)
      for (int j = 0; j < 4; ++j) L += w[p * CO + C + k] * wt[j] * texels[idx[j] * CT + k];
  }
  return L;
}

// Max over sampled parameters of |device - central difference| / (1e-4 + |cd|), for attributes and texels.
std::pair<double, double> gradient_errors(Rasterizer& r, const RasterMesh& m, const RasterTexture& tex,
                                          const std::vector<Camera>& cams, size_t* nonzero) {
  r.poison_outputs = true;
  r.set_mesh(m);
  r.set_texture(tex);
  const std::vector<float> bg(m.channels + tex.channels, 0.5f);
  const auto img = r.render(cams, bg);
  const std::vector<float> w = test::random_floats(img.image.size(), 21);
  const auto g = r.backward(w);
  std::vector<double> attr(m.attributes.begin(), m.attributes.end()),
      texels(tex.texels.begin(), tex.texels.end());
  const double h = 1e-3;
  std::mt19937 rng(5);
  double worst_a = 0, worst_t = 0;
  *nonzero = 0;
  auto check = [&](std::vector<double>& x, const std::vector<float>& dev, double& worst) {
    for (int s = 0; s < 150; ++s) {
      const size_t i = rng() % x.size();
      const double x0 = x[i];
      x[i] = x0 + h;
      const double lp = image_loss(img, m, attr, tex, texels, w);
      x[i] = x0 - h;
      const double lm = image_loss(img, m, attr, tex, texels, w);
      x[i] = x0;
      const double cd = (lp - lm) / (2 * h);
      *nonzero += std::abs(cd) > 1e-3;
      EXPECT_FALSE(std::isnan(dev[i]));
      worst = std::max(worst, std::abs(dev[i] - cd) / (1e-4 + 1e-4 * std::abs(cd)) * 1e-4);
    }
  };
  check(attr, g.attributes, worst_a);
  check(texels, g.texture, worst_t);
  return {worst_a, worst_t};
}

}  // namespace

TEST(Rasterizer, GradientsMatchFiniteDifferencesAndTheMutationFails) {
  // Big triangles over few, odd-sized pixels: many pixels per vertex and texel.
  const RasterMesh m = test::random_soup(60, 3, 9, 0.35f);
  const RasterTexture tex = test::random_texture(9, 7, 2, 10);
  const auto cams = test::mixed_cameras(41, 37);
  Rasterizer good(test::context());
  size_t nonzero = 0;
  const auto [ea, et] = gradient_errors(good, m, tex, cams, &nonzero);
  EXPECT_LT(ea, 1e-4) << "attribute gradient";
  EXPECT_LT(et, 1e-4) << "texel gradient";
  EXPECT_GT(nonzero, 150u);
  Rasterizer mutated(test::context(), "-DCTRLAVATAR_MUTATE_BACKWARD=1");
  const auto [ma, mt] = gradient_errors(mutated, m, tex, cams, &nonzero);
  std::printf("gradient check: attributes %.3g texels %.3g; mutated %.3g %.3g\n", ea, et, ma, mt);
  EXPECT_GT(ma, 1e-3) << "the mutated attribute gradient must fail the check";
  EXPECT_GT(mt, 1e-3) << "the mutated texel gradient must fail the check";
}

TEST(Rasterizer, BitIdenticalAcrossPoclThreadCounts) {
  // The probe's scene, here (see raster_probe.cpp).
  Rasterizer r(test::context());
  r.set_mesh(test::random_soup(3000, 3, 11, 0.1f));
  r.set_texture(test::random_texture(37, 29, 2, 12));
  const auto img = r.render(test::mixed_cameras(131, 97), {0.5f, 1.0f, 0.25f, 0.75f, 1.0f});
  std::vector<float> g(img.image.size());
  for (size_t i = 0; i < g.size(); ++i) g[i] = static_cast<float>((i * 2654435761u) % 1000) * 1e-3f - 0.5f;
  const auto grad = r.backward(g);
  char here[128];
  std::snprintf(
      here, sizeof here, "image=%016llx ids=%016llx grads=%016llx",
      static_cast<unsigned long long>(test::fnv(img.image)),
      static_cast<unsigned long long>(test::fnv(img.ids, test::fnv(img.barys, test::fnv(img.depth)))),
      static_cast<unsigned long long>(test::fnv(grad.attributes, test::fnv(grad.texture))));
  for (const char* threads : {"1", "2"}) {
    std::string out;
    const int status = test::run_command(
        std::string("POCL_MAX_PTHREAD_COUNT=") + threads + " " + CTRLAVATAR_RASTER_PROBE, out);
    ASSERT_EQ(status, 0) << out;
    EXPECT_EQ(out.substr(0, out.find('\n')), here) << "POCL_MAX_PTHREAD_COUNT=" << threads;
    if (test::context().device().platform_name.find("Portable Computing Language") != std::string::npos &&
        test::context().device().compute_units >= 2) {
      // The setting really changed PoCL's thread count (it reports it as compute units).
      EXPECT_NE(out.find(std::string("compute_units=") + threads + "\n"), std::string::npos) << out;
    }
  }
}

TEST(Rasterizer, AScanQuadShowsItsTextureTheRightWayUp) {
  // A quad over the whole front view with uv (0,0) at the bottom left, and a 4 x 2 image whose
  // top-left texel is red: that texel must appear at the top left of the render (v up, row 0 top).
  geometry::TriangleMesh quad;
  quad.positions = {-1, -1, 0, 1, -1, 0, 1, 1, 0, -1, 1, 0};
  quad.uvs = {0, 0, 1, 0, 1, 1, 0, 1};
  quad.triangles = {0, 1, 2, 0, 2, 3};
  quad.colors = {255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255};
  geometry::RgbImage image;
  image.width = 4, image.height = 2;
  image.rgb.assign(4 * 2 * 3, 0);
  image.rgb[0] = 255;                    // (0, 0): top left, red
  image.rgb[(1 * 4 + 3) * 3 + 2] = 255;  // (3, 1): bottom right, blue
  Rasterizer r(test::context());
  r.set_mesh(raster_mesh(quad));
  r.set_texture(raster_texture(image));
  const auto img = r.render({reference_views(Vector3d::Zero(), 64)[0]}, std::vector<float>(6, 0.5f));
  ASSERT_EQ(img.channels, 6);
  auto at = [&](int x, int y, int k) { return img.image[img.pixel(0, x, y) * 6 + k]; };
  EXPECT_NEAR(at(2, 2, 3), 1.0f, 1e-6);  // top left: red texel (clamped at the border)
  EXPECT_NEAR(at(2, 2, 5), 0.0f, 1e-6);
  EXPECT_NEAR(at(61, 61, 5), 1.0f, 1e-6);  // bottom right: blue texel
  EXPECT_NEAR(at(61, 61, 3), 0.0f, 1e-6);
  // Vertex colours: the bottom-left corner (vertex 0) is red, the top-right (vertex 2) blue.
  EXPECT_NEAR(at(0, 63, 0), 1.0f, 0.05f);
  EXPECT_NEAR(at(63, 0, 2), 1.0f, 0.05f);
}
