// Training samples of a frame: counts per part, labels against the scan and the fit, the noise,
// surface samples with normals and colours, determinism, and the on-disk cache.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "geometry/mesh/analytic_meshes.hpp"
#include "geometry/body/gltf_skin.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/dataset/point_sampling.hpp"
#include "geometry/mesh/winding_number.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

// A "body fit" inside the scan: face on top (z > 0.6), hands at both x extremes.
BodyFit fit_sphere() {
  const auto m = uv_sphere(0.98, 40, 80, false);
  BodyFit f{m.positions, m.triangles, {}};
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    const float x = m.positions[3 * v] / 0.98f, z = m.positions[3 * v + 2] / 0.98f;
    f.parts.push_back(z > 0.6f     ? BodyPart::Face
                      : x > 0.85f  ? BodyPart::LeftHand
                      : x < -0.85f ? BodyPart::RightHand
                                   : BodyPart::Body);
  }
  return f;
}

double radius(const std::vector<float>& p, size_t i) {
  return std::sqrt(double(p[3 * i]) * p[3 * i] + double(p[3 * i + 1]) * p[3 * i + 1] +
                   double(p[3 * i + 2]) * p[3 * i + 2]);
}

TEST(PointSampling, CountsLabelsNoiseAndSurfaceSamples) {
  auto& ctx = test::context();
  const auto scan = uv_sphere(1.0, 40, 80, true);
  const auto fit = fit_sphere();
  SamplingSettings st;
  const auto s = sample_frame(ctx, scan, fit, st, 3);
  EXPECT_EQ(s.count(SampleSource::Body), st.body);
  EXPECT_EQ(s.count(SampleSource::Face), st.face);
  EXPECT_EQ(s.count(SampleSource::Uniform), st.uniform);
  EXPECT_EQ(s.count(SampleSource::LeftHand), st.hand_each);
  EXPECT_EQ(s.count(SampleSource::RightHand), st.hand_each);
  ASSERT_EQ(s.points.size(), 3 * s.source.size());
  ASSERT_EQ(s.inside.size(), s.source.size());
  double sum = 0, sum2 = 0;
  size_t noisy = 0, inside = 0;
  for (size_t i = 0; i < s.source.size(); ++i) {
    const auto src = SampleSource(s.source[i]);
    const double r = radius(s.points, i);
    const bool hand = src == SampleSource::LeftHand || src == SampleSource::RightHand;
    const double surface = hand ? 0.98 : 1.0;
    if (std::fabs(r - surface) > 0.003) {
      EXPECT_EQ(s.inside[i], r < surface ? 1 : 0) << "point " << i << " r " << r;
    }
    inside += s.inside[i];
    if (src == SampleSource::Body || src == SampleSource::Face) {
      sum += r - 1;
      sum2 += (r - 1) * (r - 1);
      ++noisy;
      const double z = s.points[3 * i + 2] / r;
      if (std::fabs(z - 0.6) > 0.05) {
        EXPECT_EQ(src == SampleSource::Face, z > 0.6) << "point " << i;
      }
    }
    if (hand) {
      EXPECT_GT(std::fabs(s.points[3 * i] / r), 0.8) << "hand point " << i;
    }
  }
  EXPECT_GT(inside, s.source.size() / 4);
  const double mean = sum / double(noisy), sd = std::sqrt(sum2 / double(noisy) - mean * mean);
  EXPECT_LT(std::fabs(mean), 1.5e-3);
  EXPECT_NEAR(sd, st.noise, 0.002);  // radial part of an isotropic N(0, 1 cm)

  ASSERT_EQ(s.surface.size(), 3 * st.surface);
  ASSERT_EQ(s.surface_colors.size(), 3 * st.surface);
  for (size_t i = 0; i < st.surface; ++i) {
    const double r = radius(s.surface, i);
    EXPECT_NEAR(r, 1.0, 2e-3);
    const Eigen::Vector3d n(s.surface_normals[3 * i], s.surface_normals[3 * i + 1],
                            s.surface_normals[3 * i + 2]);
    EXPECT_NEAR(n.norm(), 1.0, 1e-5);
    EXPECT_GT(n.dot(Eigen::Vector3d(s.surface[3 * i], s.surface[3 * i + 1], s.surface[3 * i + 2]) / r), 0.99);
    EXPECT_NEAR(s.surface_colors[3 * i], 127.5 * (s.surface[3 * i] / r + 1), 4.0);
    EXPECT_EQ(s.surface_colors[3 * i + 2], 200);
  }
}

TEST(PointSampling, DeterministicFromTheSeed) {
  auto& ctx = test::context();
  const auto scan = uv_sphere(1.0, 20, 40, true);
  const auto fit = fit_sphere();
  SamplingSettings st;
  st.body = 300;
  st.face = 100;
  st.hand_each = 50;
  st.surface = 100;
  const auto a = sample_frame(ctx, scan, fit, st, 1), b = sample_frame(ctx, scan, fit, st, 1);
  EXPECT_EQ(a.points, b.points);
  EXPECT_EQ(a.inside, b.inside);
  EXPECT_EQ(a.surface, b.surface);
  EXPECT_NE(a.points, sample_frame(ctx, scan, fit, st, 2).points);  // another frame
  st.seed = 7;
  EXPECT_NE(a.points, sample_frame(ctx, scan, fit, st, 1).points);  // another seed
}

TEST(PointSampling, CacheHitsMissesAndSurvivesDamage) {
  auto& ctx = test::context();
  const auto scan = uv_sphere(1.0, 20, 40, true);
  const auto fit = fit_sphere();
  SamplingSettings st;
  st.body = 200;
  st.face = 100;
  st.hand_each = 30;
  st.surface = 50;
  SampleCache cache(test::temp_dir("samples"));
  bool hit = true;
  const auto first = cache.get(ctx, scan, fit, st, 0, &hit);
  EXPECT_FALSE(hit);
  const auto second = cache.get(ctx, scan, fit, st, 0, &hit);
  EXPECT_TRUE(hit);
  EXPECT_EQ(first.points, second.points);
  EXPECT_EQ(first.surface_colors, second.surface_colors);
  st.noise = 0.02f;
  cache.get(ctx, scan, fit, st, 0, &hit);
  EXPECT_FALSE(hit) << "other settings, other entry";
  st.noise = 0.01f;
  auto moved = scan;
  moved.positions[0] += 1e-3f;
  cache.get(ctx, moved, fit, st, 0, &hit);
  EXPECT_FALSE(hit) << "another scan, another entry";
  // Damage the entry: it is recomputed, not trusted.
  const auto path = cache.entry_path(scan, fit, st, 0);
  {
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(100);
    f.put('\x7f');
  }
  const auto again = cache.get(ctx, scan, fit, st, 0, &hit);
  EXPECT_FALSE(hit);
  EXPECT_EQ(again.points, first.points);
  cache.get(ctx, scan, fit, st, 0, &hit);
  EXPECT_TRUE(hit);
}

// The sample cache follows the one rule of host/base/cache_dir: CTRLAVATAR_NO_CACHE (--no-cache)
// turns it off as it does the program cache; off, it samples every time and writes nothing.
TEST(PointSampling, NoCacheSwitchTurnsTheSampleCacheOff) {
  setenv("XDG_CACHE_HOME", "/tmp/xdg-samples-test", 1);
  unsetenv("CTRLAVATAR_NO_CACHE");
  EXPECT_EQ(SampleCache::default_directory(),
            std::filesystem::path("/tmp/xdg-samples-test/ctrlavatar/samples"));
  setenv("CTRLAVATAR_NO_CACHE", "1", 1);
  EXPECT_TRUE(SampleCache::default_directory().empty());
  unsetenv("CTRLAVATAR_NO_CACHE");
  unsetenv("XDG_CACHE_HOME");

  auto& ctx = test::context();
  const auto scan = uv_sphere(1.0, 12, 24, true);
  const auto fit = fit_sphere();
  SamplingSettings st;
  st.body = 100;
  st.face = 20;
  st.hand_each = 10;
  st.surface = 20;
  const auto dir = test::temp_dir("no-sample-cache");
  const auto cwd = std::filesystem::current_path();
  std::filesystem::current_path(dir);  // an empty directory must not mean "the current folder"
  SampleCache off{std::filesystem::path()};
  bool hit = true;
  const auto a = off.get(ctx, scan, fit, st, 0, &hit);
  EXPECT_FALSE(hit);
  const auto b = off.get(ctx, scan, fit, st, 0, &hit);
  EXPECT_FALSE(hit) << "nothing was cached";
  EXPECT_EQ(a.points, b.points);
  EXPECT_EQ(a.points, sample_frame(ctx, scan, fit, st, 0).points);
  EXPECT_TRUE(std::filesystem::is_empty(dir)) << "a disabled cache wrote a file";
  std::filesystem::current_path(cwd);
}

}  // namespace

// Inside/outside labels on a real body mesh, as the samples of a subject use them.
TEST(WindingNumber, RealBodyMesh) {
  const auto glb = test::shared_dir() / "data" / "bodies" / "makehuman-cc0.glb";
  if (!std::filesystem::exists(glb)) GTEST_SKIP() << "needs ../shared/data";
  auto& ctx = test::context();
  const auto body = load_gltf_skin(glb).body;
  TriangleMesh m;
  for (size_t v = 0; v < body.vertex_count(); ++v)
    for (int k = 0; k < 3; ++k) m.positions.push_back(float(body.template_vertices(Eigen::Index(v), k)));
  for (Eigen::Index t = 0; t < body.triangles.rows(); ++t)
    for (int k = 0; k < 3; ++k) m.triangles.push_back(uint32_t(body.triangles(t, k)));
  WindingNumbers wn(ctx, m);
  // Joint heads (the centres of MakeHuman's joint cubes, inside the body) are inside; points in
  // front of the chest, between the knees and above the head are outside.
  std::vector<float> q;
  for (const char* name : {"spine_02", "pelvis", "thigh_l", "head", "upperarm_r"}) {
    const auto world = forward_kinematics(body, local_matrices(body, SkeletonPose::rest(body.joint_count())));
    const int j = body.find_joint(name);
    ASSERT_GE(j, 0) << name;
    for (int k = 0; k < 3; ++k) q.push_back(float(world[size_t(j)](k, 3)));
  }
  q.insert(q.end(), {0, 1.35f, 0.6f, 0, 0.45f, 0.05f, 0, 1.9f, 0});
  const auto w = wn.evaluate(q);
  const auto e = wn.evaluate_exact(q);
  const std::vector<std::uint8_t> want = {1, 1, 1, 1, 1, 0, 0, 0};
  EXPECT_EQ(inside_labels(w), want);
  EXPECT_EQ(inside_labels(e), want);
}
