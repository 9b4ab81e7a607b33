// Geometry metrics with known answers: concentric spheres (CD = the 10 mm gap, which a
// sample-to-sample distance misses), a mesh against itself (CD 0, NC 1), a sphere against its
// bounding cube (volume IoU π/6 while the bounding-box IoU is 1), a 1 cm bump on 1% of the area
// (CD-MAX ≈ 10 mm, CD small), regions from labels on either mesh, device = host, reruns.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "geometry/mesh/analytic_meshes.hpp"
#include "geometry/mesh/metrics.hpp"
#include "geometry/mesh/nearest_point.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

const double kPi = 3.14159265358979323846;

// The cube [-h, h]³, 2 triangles per side, counter-clockwise from outside.
TriangleMesh cube(double h) {
  TriangleMesh m;
  for (int i = 0; i < 8; ++i)
    for (int k = 0; k < 3; ++k) m.positions.push_back(static_cast<float>((i >> k) & 1 ? h : -h));
  const uint32_t q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                            {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : q) m.triangles.insert(m.triangles.end(), {f[0], f[1], f[2], f[0], f[2], f[3]});
  return m;
}

// A unit sphere whose cap about +z (polar angle < θ0, 1% of the area) is raised by 1 cm, falling to
// 0 over the next 0.05 rad.
TriangleMesh bumped_sphere(int rings, int segments) {
  TriangleMesh m = uv_sphere(1.0, rings, segments);
  const double theta0 = std::acos(1 - 0.02);  // cap area 2π(1 − cos θ0) = 1% of 4π
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    float* p = &m.positions[3 * v];
    const double theta = std::acos(std::clamp(double(p[2]), -1.0, 1.0));
    const double s = theta <= theta0 ? 1.0 : std::max(0.0, 1 - (theta - theta0) / 0.05);
    for (int k = 0; k < 3; ++k) p[k] = static_cast<float>(p[k] * (1 + 0.01 * s));
  }
  return m;
}

// Labels by position: 1 (face) for z > 0.8, 2 (left hand) for x > 0.8, 0 elsewhere.
std::vector<uint8_t> position_labels(const TriangleMesh& m) {
  std::vector<uint8_t> l(m.vertex_count(), 0);
  for (size_t v = 0; v < l.size(); ++v)
    l[v] = m.positions[3 * v + 2] > 0.8f ? 1 : m.positions[3 * v] > 0.8f ? 2 : 0;
  return l;
}

const RegionMetrics& region(const MeshMetrics& m, const std::string& name) {
  for (const auto& r : m.regions)
    if (r.region == name) return r;
  throw std::runtime_error("no region " + name);
}

}  // namespace

// Radii 1.00 and 1.01 m with the same tessellation: every plane of B lies 1.01× as far from the
// centre as A's, so the exact distance is 10 mm × (the plane's distance ≈ 0.999), CD = 10.0 mm
// within 1%. The nearest *sample* instead (10k samples: ~4 cm apart) adds the spacing.
TEST(MeshMetrics, ConcentricSpheresGiveTheGap) {
  auto& ctx = test::context();
  const TriangleMesh a = uv_sphere(1.0, 48, 96), b = uv_sphere(1.01, 48, 96);
  MetricsOptions o;
  o.volume_samples = 0;
  const MeshMetrics m = compare_meshes(a, b, o, &ctx);
  const auto& all = region(m, "all");
  EXPECT_EQ(all.samples_a, 10000u);
  EXPECT_NEAR(all.cd_mm, 10.0, 0.1);
  EXPECT_NEAR(all.cd_max_mm, 10.0, 0.1);
  EXPECT_GT(all.nc, 0.999);

  // Sample to sample, on the same samples (nearest_points on the device).
  const SurfaceSamples sa = sample_surface(mesh_vertices(a), mesh_triangles(a), 10000, 2 * o.seed);
  const SurfaceSamples sb = sample_surface(mesh_vertices(b), mesh_triangles(b), 10000, 2 * o.seed + 1);
  auto flat = [](const SurfaceSamples& s) {
    std::vector<float> f;
    for (Eigen::Index i = 0; i < s.points.rows(); ++i)
      for (int k = 0; k < 3; ++k) f.push_back(static_cast<float>(s.points(i, k)));
    return f;
  };
  auto mean_mm = [](const NearestResult& r) {
    double s = 0;
    for (float d2 : r.distance2) s += std::sqrt(double(d2));
    return 1000 * s / double(r.distance2.size());
  };
  const double sample_cd = 0.5 * (mean_mm(nearest_points(ctx, flat(sa), flat(sb))) +
                                  mean_mm(nearest_points(ctx, flat(sb), flat(sa))));
  std::printf("concentric spheres: CD %.4f mm (point to triangle), %.4f mm (sample to sample)\n", all.cd_mm,
              sample_cd);
  EXPECT_GT(std::abs(sample_cd - 10.0), 0.1) << "sample-to-sample must fail the 1% bound";
}

TEST(MeshMetrics, MeshAgainstItself) {
  auto& ctx = test::context();
  const TriangleMesh a = torus(0.6, 0.2, 48, 24);
  MetricsOptions o;
  o.volume_samples = 20000;
  const MeshMetrics m = compare_meshes(a, a, o, &ctx);
  const auto& all = region(m, "all");
  EXPECT_LT(all.cd_mm, 1e-9);
  EXPECT_LT(all.cd_max_mm, 1e-9);
  EXPECT_GT(all.nc, 1 - 1e-9);
  EXPECT_EQ(m.bbox_iou, 1.0);
  EXPECT_EQ(m.volume_iou, 1.0);
}

// The union of the boxes is the cube: volume IoU = vol(sphere) / vol(cube) = π/6.
TEST(MeshMetrics, SphereAgainstItsBoundingCube) {
  auto& ctx = test::context();
  const TriangleMesh s = uv_sphere(1.0, 64, 128), c = cube(1.0);
  MetricsOptions o;
  o.samples = 2000;
  const MeshMetrics m = compare_meshes(s, c, o, &ctx);
  EXPECT_NEAR(m.bbox_iou, 1.0, 1e-6);
  EXPECT_NEAR(m.volume_iou, kPi / 6, 0.01 * kPi / 6);
  EXPECT_GT(m.volume_points, 150000u);
  std::printf("sphere vs cube: volume IoU %.5f (π/6 = %.5f) over %zu points, bbox IoU %.6f\n", m.volume_iou,
              kPi / 6, m.volume_points, m.bbox_iou);
  // Shifted by half its size, the boxes overlap by half: bbox IoU = 1/3.
  TriangleMesh shifted = c;
  for (size_t v = 0; v < shifted.vertex_count(); ++v) shifted.positions[3 * v] += 1.0f;
  o.volume_samples = 0;
  const MeshMetrics h = compare_meshes(c, shifted, o, nullptr);
  EXPECT_NEAR(h.bbox_iou, 1.0 / 3.0, 1e-6);
  EXPECT_EQ(h.volume_iou, -1.0) << "no device: not measured";
}

// The bump is 10 mm above (and, inside it, below) the other surface over 1% of the area.
TEST(MeshMetrics, BumpShowsInCdMaxNotCd) {
  auto& ctx = test::context();
  const TriangleMesh a = uv_sphere(1.0, 96, 192), b = bumped_sphere(96, 192);
  MetricsOptions o;
  o.volume_samples = 0;
  const MeshMetrics m = compare_meshes(a, b, o, &ctx);
  const auto& all = region(m, "all");
  std::printf("bump: CD %.4f mm, CD-MAX %.4f mm\n", all.cd_mm, all.cd_max_mm);
  EXPECT_NEAR(all.cd_max_mm, 10.0, 0.5);
  EXPECT_LT(all.cd_mm, 0.3);
  EXPECT_GT(all.cd_mm, 0.02);
}

// Regions: the bump lies in the face region, so the face's CD is large, the hands' zero. Labels on
// B only reach A's samples through their closest triangles; the same answer with labels on both.
TEST(MeshMetrics, RegionsFromLabelsOnEitherMesh) {
  auto& ctx = test::context();
  const TriangleMesh a = uv_sphere(1.0, 64, 128), b = bumped_sphere(64, 128);
  MetricsOptions o;
  o.samples = 20000;
  o.volume_samples = 0;
  const MeshMetrics one = compare_meshes(a, b, o, &ctx, {}, position_labels(b));
  const MeshMetrics both = compare_meshes(a, b, o, &ctx, position_labels(a), position_labels(b));
  for (const MeshMetrics* m : {&one, &both}) {
    ASSERT_EQ(m->regions.size(), 3u);
    const auto& face = region(*m, "face");
    const auto& hands = region(*m, "hands");
    EXPECT_GT(face.cd_mm, 10 * region(*m, "all").cd_mm * 0.5);
    EXPECT_NEAR(face.cd_max_mm, 10.0, 0.5);
    EXPECT_LT(hands.cd_mm, 0.01);
    // z > 0.8 is 10% of the sphere's area, x > 0.8 (minus the overlap) about as much.
    EXPECT_NEAR(double(face.samples_a) / 20000, 0.1, 0.02);
    EXPECT_GT(hands.samples_b, 1000u);
  }
  EXPECT_NEAR(region(one, "face").cd_mm, region(both, "face").cd_mm, 0.05);
  EXPECT_THROW(compare_meshes(a, b, o, &ctx, std::vector<uint8_t>(3, 0)), std::invalid_argument);
}

// Distances on the device give the host's metrics within its bound (2 µm per distance, so 0.002 mm
// on CD and CD-MAX); reruns give the same bits.
TEST(MeshMetrics, DeviceEqualsHostAndRerunsAreIdentical) {
  auto& ctx = test::context();
  const TriangleMesh a = torus(0.6, 0.2, 40, 20), b = torus(0.61, 0.19, 56, 28);
  MetricsOptions o;
  o.volume_samples = 30000;
  o.distances = DistanceBackend::Host;
  const MeshMetrics host = compare_meshes(a, b, o, &ctx);
  o.distances = DistanceBackend::Device;
  const MeshMetrics dev = compare_meshes(a, b, o, &ctx), again = compare_meshes(a, b, o, &ctx);
  EXPECT_FALSE(host.distances_on_device);
  EXPECT_TRUE(dev.distances_on_device);
  const auto &h = region(host, "all"), &d = region(dev, "all"), &r = region(again, "all");
  EXPECT_NEAR(h.cd_mm, d.cd_mm, 2e-3);
  EXPECT_NEAR(h.cd_max_mm, d.cd_max_mm, 2e-3);
  // A closest point on a shared edge or vertex ties its faces; float32 and float64 may break the
  // tie differently, changing that sample's |n·n'| (a few in 10k here).
  EXPECT_NEAR(h.nc, d.nc, 1e-4);
  EXPECT_GT(h.cd_mm, 1.0);
  EXPECT_EQ(d.cd_mm, r.cd_mm);
  EXPECT_EQ(d.cd_max_mm, r.cd_max_mm);
  EXPECT_EQ(d.nc, r.nc);
  EXPECT_EQ(dev.volume_iou, again.volume_iou);
  EXPECT_GT(host.volume_iou, 0.5);
  EXPECT_LT(host.volume_iou, 1.0);
}

TEST(MeshMetrics, MeshWithoutAreaIsRefused) {
  TriangleMesh flat;
  flat.positions = {0, 0, 0, 1, 0, 0, 2, 0, 0};
  flat.triangles = {0, 1, 2};
  EXPECT_THROW(compare_meshes(flat, uv_sphere(1, 8, 16), MetricsOptions{}, nullptr), std::invalid_argument);
}
