// Top-4 influences and the corrective morph compression (geometry/deform/skin_export.hpp).
#include <gtest/gtest.h>

#include <cmath>

#include "geometry/deform/skin_export.hpp"

namespace ctrlavatar::geometry {
namespace {

TEST(TopInfluences, KeepsTheFourLargestRenormalisedWithTiesByJoint) {
  SkinningWeights w;
  // vertex 0: six influences; vertex 1: two; vertex 2: a tie at the cut (joints 7 and 3 at 0.1).
  const std::vector<std::vector<std::pair<int, double>>> rows = {
      {{5, 0.05}, {1, 0.4}, {2, 0.25}, {9, 0.15}, {4, 0.1}, {8, 0.05}},
      {{3, 0.7}, {6, 0.3}},
      {{0, 0.5}, {1, 0.2}, {2, 0.1}, {7, 0.1}, {3, 0.1}}};
  for (const auto& r : rows) {
    for (const auto& [j, x] : r) w.joints.push_back(j), w.weights.push_back(x);
    w.offsets.push_back(static_cast<uint32_t>(w.joints.size()));
  }
  const TopInfluences t = top_influences(w);
  EXPECT_EQ(t.joints.row(0), (Eigen::RowVector4i(1, 2, 9, 4)));
  EXPECT_NEAR(t.weights(0, 0), 0.4 / 0.9, 1e-15);
  EXPECT_NEAR(t.weights.row(0).sum(), 1.0, 1e-15);
  EXPECT_EQ(t.joints.row(1), (Eigen::RowVector4i(3, 6, 6, 6)));  // padding: the last kept joint, weight 0
  EXPECT_EQ(t.weights.row(1), (Eigen::RowVector4d(0.7, 0.3, 0, 0)));
  EXPECT_EQ(t.joints.row(2), (Eigen::RowVector4i(0, 1, 2, 3)));  // 0.1 at joints 2, 3, 7: lowest first
  const SkinningWeights back = to_skinning_weights(t);
  EXPECT_EQ(back.max_influences(), 4u);
  EXPECT_EQ(back.offsets, (std::vector<uint32_t>{0, 4, 6, 10}));
  SkinningWeights bad = w;
  bad.weights[0] = -0.1;
  EXPECT_THROW(top_influences(bad), std::invalid_argument);
}

// Offsets of a smooth, pose-dependent kind: V points on a unit sphere (scaled to 0.3 m), F frames,
// three Gaussian bulges whose amplitudes follow sines of the frame (both signs), up to 2 cm.
Eigen::MatrixXd bulges(Eigen::Index nv, Eigen::Index nf, double noise = 0.0) {
  Eigen::MatrixXd d(nf, 3 * nv);
  const Eigen::Vector3d centres[3] = {{0, 0.3, 0}, {0.3, 0, 0}, {0, 0, -0.3}};
  uint32_t state = 12345;
  const auto rnd = [&state] { return (state = state * 1664525u + 1013904223u) / 4294967296.0 - 0.5; };
  for (Eigen::Index v = 0; v < nv; ++v) {
    // Fibonacci sphere.
    const double z = 1 - 2 * (v + 0.5) / nv, r = std::sqrt(1 - z * z), phi = v * 2.399963229728653;
    const Eigen::Vector3d x = 0.3 * Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z),
                          n = x.normalized();
    for (Eigen::Index f = 0; f < nf; ++f) {
      Eigen::Vector3d o = Eigen::Vector3d::Zero();
      for (int b = 0; b < 3; ++b) {
        const double amp = 0.02 * std::sin(0.13 * (b + 1) * f + b);
        o += amp * std::exp(-(x - centres[b]).squaredNorm() / (2 * 0.1 * 0.1)) * n;
      }
      for (int c = 0; c < 3; ++c) d(f, 3 * v + c) = o(c) + noise * rnd();
    }
  }
  return d;
}

TEST(MorphCompression, MeetsItsToleranceWithAtMostEightTargetsInZeroOne) {
  const Eigen::MatrixXd d = bulges(400, 90);
  MorphCompressionOptions o;
  o.mean_tolerance = 1e-4;  // tighter than the export's 1 mm, so more than one level is needed
  o.max_tolerance = 5e-4;
  const MorphCompression c = compress_morphs(d, o);
  ASSERT_TRUE(c.met_tolerance);
  const MorphLevel& l = c.levels[c.chosen];
  EXPECT_LE(l.target_count(), 8u);
  EXPECT_LE(l.mean_error, 1e-4);
  EXPECT_LE(l.max_error, 5e-4);
  EXPECT_GE(l.weights.minCoeff(), 0.0);
  EXPECT_LE(l.weights.maxCoeff(), 1.0);
  EXPECT_EQ(l.names.size(), l.target_count());
  // Three sign-changing components: three ± pairs (6 targets) are exact; the refinement does it
  // with fewer, and without it (the ± pair weights, least-squares targets) it takes all six.
  ASSERT_GE(c.levels.size(), 7u);
  EXPECT_LT(c.levels[6].max_error, 1e-9);
  EXPECT_LE(l.target_count(), 4u);
  MorphCompressionOptions plain = o;
  plain.refine_iterations = 0;
  const MorphCompression p = compress_morphs(d, plain);
  ASSERT_TRUE(p.met_tolerance);
  EXPECT_EQ(p.levels[p.chosen].target_count(), 6u);
  EXPECT_EQ(p.levels[p.chosen].components, 3u);
  // The refinement minimises the squared error: never above its start's at any K.
  const auto squared = [&d](const MorphLevel& level) {
    double sum = 0;
    for (Eigen::Index f = 0; f < d.rows(); ++f)
      sum += (d.row(f).transpose() - level.offsets(static_cast<size_t>(f))).squaredNorm();
    return sum;
  };
  for (size_t k = 1; k < std::min(p.levels.size(), c.levels.size()); ++k)
    EXPECT_LE(squared(c.levels[k]), squared(p.levels[k]) * (1 + 1e-9) + 1e-18)
        << "K=" << k;  // + rounding at an exact fit
  for (size_t i = 0; i < c.chosen; ++i)
    EXPECT_TRUE(c.levels[i].mean_error > 1e-4 || c.levels[i].max_error > 5e-4);
  // Their reported error is what their targets reproduce.
  double worst = 0;
  for (Eigen::Index f = 0; f < d.rows(); ++f) {
    const Eigen::VectorXd r = d.row(f).transpose() - l.offsets(static_cast<size_t>(f));
    for (Eigen::Index v = 0; v < d.cols() / 3; ++v) worst = std::max(worst, r.segment<3>(3 * v).norm());
  }
  EXPECT_NEAR(worst, l.max_error, 1e-15);
}

TEST(MorphCompression, StopsAtTheTargetBudgetAndSaysSoWhenTheToleranceIsOutOfReach) {
  const Eigen::MatrixXd d = bulges(300, 60, 0.004);  // white noise: no low-rank basis reaches 0.1 mm max
  MorphCompressionOptions o;
  o.max_targets = 5;
  o.max_tolerance = 1e-4;
  const MorphCompression c = compress_morphs(d, o);
  EXPECT_FALSE(c.met_tolerance);
  EXPECT_EQ(c.chosen, c.levels.size() - 1);
  for (const auto& l : c.levels) {
    EXPECT_LE(l.target_count(), 5u);
    if (l.target_count()) {
      EXPECT_GE(l.weights.minCoeff(), 0.0);
      EXPECT_LE(l.weights.maxCoeff(), 1.0);
    }
  }
  o.max_targets = 9;
  EXPECT_THROW(compress_morphs(d, o), std::invalid_argument);
  EXPECT_THROW(compress_morphs(Eigen::MatrixXd(3, 7)), std::invalid_argument);
  Eigen::MatrixXd nan = d;
  nan(1, 1) = NAN;
  EXPECT_THROW(compress_morphs(nan), std::invalid_argument);
}

TEST(MorphCompression, OneSignedComponentNeedsOneTarget) {
  // A bulge that only ever grows (amplitude ≥ 0): one target, weight = amplitude / max.
  Eigen::MatrixXd d = Eigen::MatrixXd::Zero(10, 30);
  for (int f = 0; f < 10; ++f)
    for (int v = 0; v < 10; ++v) d(f, 3 * v + 1) = 0.001 * f * (v + 1);
  const MorphCompression c = compress_morphs(d);
  ASSERT_GE(c.levels.size(), 2u);
  EXPECT_EQ(c.levels[1].target_count(), 1u);
  EXPECT_EQ(c.chosen, 1u);
  EXPECT_NEAR(c.levels[1].weights(9, 0), 1.0, 1e-12);
  EXPECT_NEAR(c.levels[1].weights(0, 0), 0.0, 1e-12);
  EXPECT_LT(c.levels[1].max_error, 1e-12);
}

}  // namespace
}  // namespace ctrlavatar::geometry
