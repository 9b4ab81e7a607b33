// The canonical mesh's acceptance checks (geometry/avatar/canonical_checks.hpp) and the finger cut
// under them (geometry/mesh/finger_cut.hpp), on the built-in body's own canonical surface: its
// fingers are apart by construction (6–7 mm gaps), so the checks must pass there, and fail when a
// web joins two fingers, a finger is lost, the surface is opened or a component was discarded.
#include <gtest/gtest.h>

#include <algorithm>
#include <stdexcept>

#include "geometry/avatar/canonical_checks.hpp"
#include "geometry/body/body_loader.hpp"
#include "geometry/mesh/finger_cut.hpp"

namespace ctrlavatar::geometry {
namespace {

struct CanonicalSurface {
  CanonicalBody body;
  Vertices vertices;
  Triangles triangles;
};

const CanonicalSurface& builtin_surface() {
  static const CanonicalSurface s = [] {
    CanonicalSurface out;
    out.body = make_canonical_body(load_body("builtin"), {}, true, "test");
    const auto& v = out.body.canonical_vertices;
    out.vertices.resize(static_cast<Eigen::Index>(v.size() / 3), 3);
    for (Eigen::Index i = 0; i < out.vertices.rows(); ++i)
      for (int a = 0; a < 3; ++a) out.vertices(i, a) = v[3 * static_cast<size_t>(i) + static_cast<size_t>(a)];
    out.triangles = out.body.shaped.triangles;
    return out;
  }();
  return s;
}

FingerCutOptions reach_of(const CanonicalBody& body) {
  // 1.5× the knuckle spacing, as check_canonical_mesh takes it.
  const auto f = canonical_fingers(body, "left");
  double s = 0;
  for (size_t k = 1; k + 1 < f.size(); ++k) s += (f[k].points[0] - f[k + 1].points[0]).norm();
  FingerCutOptions o;
  o.reach = 1.5 * s / double(f.size() - 2);
  return o;
}

// A triangle of the surface whose three vertices are all nearest to `finger`'s chain and beyond
// its cut, the farthest along the finger (so well clear of the cut).
Eigen::Index triangle_on_finger(const CanonicalSurface& s, const std::vector<FingerChain>& fingers,
                                size_t finger) {
  const auto& c = fingers[finger].points;
  const Eigen::Vector3d u = (c[1] - c[0]).normalized();
  Eigen::Index best = -1;
  double best_along = -1e9;
  for (Eigen::Index t = 0; t < s.triangles.rows(); ++t) {
    const Eigen::Vector3d x = s.vertices.row(s.triangles(t, 0)).transpose();
    double along = (x - c[0]).dot(u);
    bool near = true;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d p = s.vertices.row(s.triangles(t, k)).transpose();
      near = near && (p - c[1]).norm() < 0.6 * (c[1] - c[0]).norm();
    }
    if (near && along > best_along && along < (c[2] - c[0]).dot(u)) best_along = along, best = t;
  }
  return best;
}

TEST(FingerCut, TheBuiltinBodysHandsFallIntoFiveFingersApart) {
  const auto& s = builtin_surface();
  for (const char* side : {"left", "right"}) {
    const auto fingers = canonical_fingers(s.body, side);
    ASSERT_EQ(fingers.size(), 5u);
    const FingerCut cut = cut_fingers(s.vertices, s.triangles, fingers, reach_of(s.body));
    EXPECT_EQ(cut.pieces, 5) << side;
    EXPECT_EQ(cut.fingers_apart(), 5) << side;
    EXPECT_TRUE(cut.separate()) << side;
    ASSERT_EQ(cut.piece_area.size(), 5u);
    // Each piece is a finger, not a crumb: within 3× of the others.
    const double lo = *std::min_element(cut.piece_area.begin(), cut.piece_area.end());
    const double hi = *std::max_element(cut.piece_area.begin(), cut.piece_area.end());
    EXPECT_LT(hi, 3 * lo) << side;
  }
}

TEST(FingerCut, AWebBetweenTwoFingersOrALostFingerIsSeen) {
  const auto& s = builtin_surface();
  const auto fingers = canonical_fingers(s.body, "left");
  const FingerCutOptions o = reach_of(s.body);
  // A web: two triangles bridging the index (1) and middle (2) fingers, sharing an edge with each.
  const Eigen::Index a = triangle_on_finger(s, fingers, 1), b = triangle_on_finger(s, fingers, 2);
  ASSERT_GE(a, 0);
  ASSERT_GE(b, 0);
  Triangles webbed(s.triangles.rows() + 2, 3);
  webbed.topRows(s.triangles.rows()) = s.triangles;
  webbed.row(s.triangles.rows()) << s.triangles(a, 1), s.triangles(a, 0), s.triangles(b, 0);
  webbed.row(s.triangles.rows() + 1) << s.triangles(b, 1), s.triangles(b, 0), s.triangles(a, 0);
  const FingerCut web = cut_fingers(s.vertices, webbed, fingers, o);
  EXPECT_EQ(web.pieces, 4);
  EXPECT_EQ(web.fingers_apart(), 3);
  EXPECT_EQ(web.piece_of_finger[1], web.piece_of_finger[2]);
  EXPECT_FALSE(web.separate());

  // A lost finger: the pinky's triangles beyond its cut removed.
  const FingerCut whole = cut_fingers(s.vertices, s.triangles, fingers, o);
  std::vector<Eigen::Index> kept;
  const auto& p = fingers[4].points;
  const Eigen::Vector3d u = (p[1] - p[0]).normalized(), cut = p[0] + 0.5 * (p[1] - p[0]);
  auto chain_distance = [&](const Eigen::Vector3d& x, const FingerChain& c) {
    double d = 1e9;
    for (size_t k = 0; k + 1 < c.points.size(); ++k) {
      const Eigen::Vector3d ab = c.points[k + 1] - c.points[k];
      const double t = std::clamp((x - c.points[k]).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
      d = std::min(d, (x - c.points[k] - t * ab).norm());
    }
    return d;
  };
  for (Eigen::Index t = 0; t < s.triangles.rows(); ++t) {
    const Eigen::Vector3d x = s.vertices.row(s.triangles(t, 0)).transpose();
    bool nearest_pinky = chain_distance(x, fingers[4]) < o.reach;
    for (size_t f = 0; f < 4; ++f)
      nearest_pinky = nearest_pinky && chain_distance(x, fingers[4]) < chain_distance(x, fingers[f]);
    if (!(nearest_pinky && (x - cut).dot(u) > 0)) kept.push_back(t);
  }
  Triangles lost(static_cast<Eigen::Index>(kept.size()), 3);
  for (size_t i = 0; i < kept.size(); ++i) lost.row(static_cast<Eigen::Index>(i)) = s.triangles.row(kept[i]);
  const FingerCut missing = cut_fingers(s.vertices, lost, fingers, o);
  EXPECT_TRUE(whole.separate());
  EXPECT_EQ(missing.pieces, 4);
  EXPECT_EQ(missing.piece_of_finger[4], -1);
  EXPECT_FALSE(missing.separate());
}

TEST(FingerCut, RefusesBadChainsAndOptions) {
  const auto& s = builtin_surface();
  auto fingers = canonical_fingers(s.body, "left");
  FingerCutOptions o = reach_of(s.body);
  FingerCutOptions bad = o;
  bad.reach = 0;
  EXPECT_THROW(cut_fingers(s.vertices, s.triangles, fingers, bad), std::invalid_argument);
  bad = o;
  bad.cut_fraction = 1;
  EXPECT_THROW(cut_fingers(s.vertices, s.triangles, fingers, bad), std::invalid_argument);
  auto short_chain = fingers;
  short_chain[0].points.resize(1);
  EXPECT_THROW(cut_fingers(s.vertices, s.triangles, short_chain, o), std::invalid_argument);
  Triangles past = s.triangles;
  past(0, 0) = static_cast<int>(s.vertices.rows());
  EXPECT_THROW(cut_fingers(s.vertices, past, fingers, o), std::invalid_argument);
}

TEST(CanonicalChecks, PassOnTheBodyAndNameEachFailure) {
  const auto& s = builtin_surface();
  const CanonicalChecks ok = check_canonical_mesh(s.vertices, s.triangles, s.body, -1, 0);
  EXPECT_TRUE(ok.failures.empty()) << (ok.failures.empty() ? "" : ok.failures[0]);
  EXPECT_EQ(ok.euler_characteristic, 2);
  EXPECT_DOUBLE_EQ(ok.kept_area_fraction, 1.0);
  EXPECT_TRUE(ok.to_json()["passed"].get<bool>());
  EXPECT_EQ(ok.to_json()["hands"]["right"]["pieces"].get<int>(), 5);

  // 2% of the area discarded by the extraction.
  const CanonicalChecks lost_area = check_canonical_mesh(s.vertices, s.triangles, s.body, 0.98, 0.02);
  ASSERT_EQ(lost_area.failures.size(), 1u);
  EXPECT_NE(lost_area.failures[0].find("98.0"), std::string::npos) << lost_area.failures[0];

  // An open surface: one triangle removed.
  const Triangles open = s.triangles.bottomRows(s.triangles.rows() - 1);
  const CanonicalChecks holed = check_canonical_mesh(s.vertices, open, s.body, -1, 0);
  ASSERT_FALSE(holed.failures.empty());
  EXPECT_NE(holed.failures[0].find("Euler characteristic 1"), std::string::npos) << holed.failures[0];
  EXPECT_FALSE(holed.to_json()["passed"].get<bool>());
  EXPECT_NE(canonical_checks_summary(holed).find("FAIL"), std::string::npos);
  EXPECT_NE(canonical_checks_summary(ok).find("pass"), std::string::npos);
}

}  // namespace
}  // namespace ctrlavatar::geometry
