// The canonical mesh's hands from the body (geometry/avatar/body_hands.hpp), on the built-in body:
// away from the hands the field is the network's bit for bit; past the blend it is k times the
// signed distance to the body, against a float64 brute-force reference (every triangle's exact
// distance, the sign from the exact winding number); its gradients match finite differences of
// its values across the blend; and a "network" that has fused the fingers into a mitten (the body
// dilated by 4 mm, closing the 6–7 mm gaps) extracts with five fingers apart once the body's
// hands are blended in (and with fewer without: the check can fail).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "geometry/avatar/body_hands.hpp"
#include "geometry/avatar/canonical_checks.hpp"
#include "geometry/body/body_loader.hpp"
#include "geometry/mesh/finger_cut.hpp"
#include "geometry/mesh/marching_cubes.hpp"
#include "geometry/mesh/mesh_distance.hpp"
#include "tests/support/test_context.hpp"

namespace ctrlavatar::geometry {
namespace {

constexpr double kSlope = 100;  // logits per metre, the shipped presets' margin

const CanonicalBody& body() {
  static const CanonicalBody b = make_canonical_body(load_body("builtin"), {}, true, "test");
  return b;
}

Vertices body_vertices() {
  const auto& v = body().canonical_vertices;
  Vertices out(Eigen::Index(v.size() / 3), 3);
  for (Eigen::Index i = 0; i < out.rows(); ++i)
    for (int a = 0; a < 3; ++a) out(i, a) = v[3 * size_t(i) + size_t(a)];
  return out;
}

// float64 references: the exact distance over every triangle and the exact winding number.
double reference_signed_distance(const Eigen::Vector3d& p) {
  static const Vertices V = body_vertices();
  const Triangles& T = body().shaped.triangles;
  double best = 1e30, winding = 0;
  for (Eigen::Index t = 0; t < T.rows(); ++t) {
    const Eigen::Vector3d a = V.row(T(t, 0)).transpose(), b = V.row(T(t, 1)).transpose(),
                          c = V.row(T(t, 2)).transpose();
    best = std::min(best, point_triangle_distance(p, a, b, c));
    const Eigen::Vector3d x = a - p, y = b - p, z = c - p;
    const double lx = x.norm(), ly = y.norm(), lz = z.norm();
    winding +=
        2 * std::atan2(x.dot(y.cross(z)), lx * ly * lz + x.dot(y) * lz + y.dot(z) * lx + z.dot(x) * ly);
  }
  winding /= 4 * M_PI;
  return winding > 0.5 ? best : -best;
}

// A smooth stand-in for the network, with its exact gradient.
CallbackField smooth_inner() {
  auto f = [](const double* p) { return 30 * std::sin(3 * p[0]) * std::cos(2 * p[1]) + 20 * p[2] - 5; };
  return CallbackField(
      [f](const double* p, size_t n, double* out) {
        for (size_t i = 0; i < n; ++i) out[i] = f(p + 3 * i);
      },
      [](const double* p, size_t n, double* g) {
        for (size_t i = 0; i < n; ++i) {
          const double x = p[3 * i], y = p[3 * i + 1];
          g[3 * i] = 90 * std::cos(3 * x) * std::cos(2 * y);
          g[3 * i + 1] = -60 * std::sin(3 * x) * std::sin(2 * y);
          g[3 * i + 2] = 20;
        }
      });
}

std::vector<float> values_of(GridField& field, const std::vector<Eigen::Vector3d>& points) {
  std::vector<float> xyz, out(points.size());
  for (const auto& p : points)
    for (int a = 0; a < 3; ++a) xyz.push_back(float(p(a)));
  AllocationLog log;
  field.values(test::context(), xyz.data(), points.size(), points.size(), out.data(), log);
  return out;
}

std::vector<Eigen::Vector3d> gradients_of(GridField& field, const std::vector<Eigen::Vector3d>& points) {
  std::vector<float> xyz, out(3 * points.size());
  for (const auto& p : points)
    for (int a = 0; a < 3; ++a) xyz.push_back(float(p(a)));
  AllocationLog log;
  field.gradients(test::context(), xyz.data(), points.size(), points.size(), out.data(), log);
  std::vector<Eigen::Vector3d> g;
  for (size_t i = 0; i < points.size(); ++i) g.emplace_back(out[3 * i], out[3 * i + 1], out[3 * i + 2]);
  return g;
}

// The points (as floats, the way the grid passes them) within `pad`·L of the box of the hand's
// vertices, at t = (x − wrist)·u within [t_lo, t_hi]·L.
std::vector<Eigen::Vector3d> hand_points(const HandRegion& h, double pad, double t_lo, double t_hi, size_t n,
                                         unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<Eigen::Vector3d> out;
  while (out.size() < n) {
    Eigen::Vector3d p;
    for (int a = 0; a < 3; ++a) {
      const double lo = h.hand_lower(a) - pad * h.length, hi = h.hand_upper(a) + pad * h.length;
      p(a) = float(lo + u(rng) * (hi - lo));
    }
    const double t = (p - h.wrist).dot(h.axis) / h.length;
    if (t >= t_lo && t <= t_hi) out.push_back(p);
  }
  return out;
}

TEST(BodyHands, TheRegionsLieBeyondEachWristAndHoldTheHands) {
  const auto hands = body_hand_regions(body());
  for (const auto& h : hands) {
    EXPECT_NEAR(h.axis.norm(), 1.0, 1e-12) << h.side;
    // The built-in body's T-pose: the left hand at +x, the right at −x.
    EXPECT_GT(h.axis.x() * (h.side == "left" ? 1 : -1), 0.9) << h.side;
    EXPECT_GT(h.length, 0.10) << h.side;
    EXPECT_LT(h.length, 0.30) << h.side;
    EXPECT_TRUE((h.wrist.array() > h.lower.array()).all() && (h.wrist.array() < h.upper.array()).all())
        << h.side;
    EXPECT_EQ(h.blend(h.wrist), 0.0) << h.side;
    EXPECT_EQ(h.blend(h.wrist + 0.5 * h.length * h.axis), 1.0) << h.side;
  }
  // The hands' boxes are apart and far from the torso.
  EXPECT_LT(hands[1].upper.x(), hands[0].lower.x());
}

TEST(BodyHands, AwayFromTheHandsTheFieldIsTheNetworksBitForBit) {
  CallbackField inner = smooth_inner(), reference = smooth_inner();
  BodyHandsField field(test::context(), inner, body(), kSlope);
  const auto hands = field.hands();
  std::vector<Eigen::Vector3d> points = {Eigen::Vector3d(0, 0.2, 0.05), Eigen::Vector3d(0.1, -0.5, 0)};
  for (const auto& h : hands) {
    points.push_back(h.wrist - 0.05 * h.axis);                   // the forearm
    points.push_back(h.wrist + 0.05 * h.length * h.axis);        // before the blend starts
    points.push_back(h.upper + Eigen::Vector3d(0.01, 0, 0.01));  // beside the box
  }
  const auto got = values_of(field, points), want = values_of(reference, points);
  for (size_t i = 0; i < points.size(); ++i) EXPECT_EQ(got[i], want[i]) << i;
  EXPECT_EQ(field.points_blended(), 0u);
}

TEST(BodyHands, PastTheBlendTheFieldIsTheBodysSignedDistance) {
  CallbackField inner = smooth_inner();
  BodyHandsField field(test::context(), inner, body(), kSlope);
  for (const auto& h : field.hands()) {
    // Fingers and palm (before the fade beyond the hand's box): half the points within 3 mm of
    // the surface, where the sign is hardest.
    auto points = hand_points(h, 0.15, 0.3, 1.2, 60, h.side == "left" ? 1 : 2);
    std::mt19937 rng(7);
    std::normal_distribution<double> g(0, 0.003);
    const auto& v = body().canonical_vertices;
    for (size_t k = 0, i = 0; k < 60 && i < v.size() / 3; ++i) {
      const Eigen::Vector3d p(v[3 * i], v[3 * i + 1], v[3 * i + 2]);
      if ((p - h.wrist).dot(h.axis) < 0.3 * h.length || (i % 7) != 0) continue;
      Eigen::Vector3d q = p + Eigen::Vector3d(g(rng), g(rng), g(rng));
      points.push_back(q.cast<float>().cast<double>());
      ++k;
    }
    const auto got = values_of(field, points);
    size_t inside = 0;
    for (size_t i = 0; i < points.size(); ++i) {
      ASSERT_EQ(h.blend(points[i]), 1.0);
      const double d = reference_signed_distance(points[i]);
      inside += d > 0;
      // Far from the surface a sign error would be caught; within 0.2 mm the sign may go either way.
      if (std::abs(d) < 2e-4) continue;
      EXPECT_NEAR(got[i], kSlope * d, 1e-4 * kSlope * std::abs(d) + 1e-5) << h.side << " point " << i;
    }
    EXPECT_GT(inside, 10u) << h.side;  // both sides of the surface were tried
    EXPECT_LT(inside, points.size() - 10) << h.side;
  }
  EXPECT_GT(field.points_blended(), 200u);
}

TEST(BodyHands, GradientsMatchFiniteDifferencesAcrossTheBlend) {
  CallbackField inner = smooth_inner();
  BodyHandsField field(test::context(), inner, body(), kSlope);
  for (const auto& h : field.hands()) {
    std::vector<Eigen::Vector3d> points;
    for (const auto& p : hand_points(h, 0.25, 0.05, 0.6, 400, 11))
      if (std::abs(reference_signed_distance(p)) > 0.004 && points.size() < 40) points.push_back(p);
    ASSERT_EQ(points.size(), 40u);
    const auto g = gradients_of(field, points);
    // Central differences at two steps; where they disagree the probes straddle a kink of the
    // distance (the medial axis of a finger or a gap) and the axis is skipped — rarely.
    const double step = 2e-4;
    size_t in_blend = 0, in_fade = 0, compared = 0;
    for (size_t i = 0; i < points.size(); ++i) {
      const double a = h.blend(points[i]);
      const double t = (points[i] - h.wrist).dot(h.axis) / h.length;
      in_blend += a > 0 && t < 0.25;
      in_fade += a > 0 && a < 1 && t > 0.25;
      std::vector<Eigen::Vector3d> probe;
      for (int c = 0; c < 3; ++c)
        for (double s : {step, -step, step / 2, -step / 2})
          probe.push_back(points[i] + s * Eigen::Vector3d::Unit(c));
      const auto f = values_of(field, probe);
      for (int c = 0; c < 3; ++c) {
        const double fd = (double(f[size_t(4 * c)]) - double(f[size_t(4 * c + 1)])) / (2 * step);
        const double fd_half = (double(f[size_t(4 * c + 2)]) - double(f[size_t(4 * c + 3)])) / step;
        if (std::abs(fd - fd_half) > 0.01 * g[i].norm() + 0.2) continue;
        ++compared;
        EXPECT_NEAR(g[i](c), fd, 0.02 * g[i].norm() + 0.5) << h.side << " point " << i << " axis " << c;
      }
    }
    EXPECT_GE(compared, 3 * points.size() * 9 / 10) << h.side;
    EXPECT_GT(in_blend, 5u) << h.side;  // the (k d − f_net) ∇α term along the axis was exercised
    EXPECT_GT(in_fade, 5u) << h.side;   // and the fade's
  }
}

// The fingers of a mitten network come apart: the left hand and forearm extracted at 2 mm cells.
FingerCut extract_left_hand(GridField& field, const HandRegion& h) {
  auto& ctx = test::context();
  OccupancyGridOptions o;
  o.box.lower = h.lower;
  o.box.upper = h.upper;
  o.base_resolution = 16;
  o.resolution = 128;
  o.lipschitz_margin = kSlope;
  MemoryBudget budget;
  budget.max_alloc_bytes = size_t{1} << 30;
  budget.total_bytes = size_t{2} << 30;
  AllocationLog log;
  const OccupancyGrid grid = evaluate_occupancy_grid(ctx, field, o, budget, log);
  MarchingOptions m;
  const MarchedMesh mesh = march_occupancy_grid(ctx, grid, &field, m, budget, log);
  const auto fingers = canonical_fingers(body(), "left");
  double spacing = 0;
  for (size_t k = 1; k + 1 < fingers.size(); ++k)
    spacing += (fingers[k].points[0] - fingers[k + 1].points[0]).norm();
  FingerCutOptions cut;
  cut.reach = 1.5 * spacing / double(fingers.size() - 2);
  return cut_fingers(mesh.vertices, mesh.triangles, fingers, cut);
}

TEST(BodyHands, AMittenNetworkExtractsWithFiveFingersApart) {
  const auto h = body_hand_regions(body())[0];
  Vertices V = body_vertices();
  auto tree = std::make_shared<TriangleTree>(V, body().shaped.triangles);
  // The body dilated by 4 mm, positive inside, k logits per metre: the gaps between fingers close.
  CallbackField mitten([tree](const double* p, size_t n, double* out) {
    for (size_t i = 0; i < n; ++i) {
      int t = -1;
      Eigen::Vector3d c;
      const Eigen::Vector3d x(p[3 * i], p[3 * i + 1], p[3 * i + 2]);
      const double d = tree->closest(x, t, c);
      const auto& T = tree->triangles();
      const Eigen::Vector3d a = tree->vertices().row(T(t, 0)).transpose(),
                            b = tree->vertices().row(T(t, 1)).transpose(),
                            e = tree->vertices().row(T(t, 2)).transpose();
      const double side = (x - c).dot((b - a).cross(e - a)) > 0 ? -1 : 1;  // outward normal: outside
      out[i] = kSlope * (side * d + 0.004);
    }
  });
  const FingerCut alone = extract_left_hand(mitten, h);
  EXPECT_LT(alone.fingers_apart(), 5) << "the dilated body should fuse its fingers";
  BodyHandsField field(test::context(), mitten, body(), kSlope);
  const FingerCut blended = extract_left_hand(field, h);
  EXPECT_EQ(blended.pieces, 5);
  EXPECT_EQ(blended.fingers_apart(), 5);
  EXPECT_TRUE(blended.separate());
}

TEST(BodyHands, RefusesWhatItCannotUse) {
  CallbackField inner = smooth_inner();
  EXPECT_THROW(BodyHandsField(test::context(), inner, body(), 0.0), std::invalid_argument);
  CanonicalBody no_labels = body();
  no_labels.shaped.part_labels.clear();
  EXPECT_THROW(body_hand_regions(no_labels), std::invalid_argument);
  CanonicalBody no_hands = body();
  for (auto& p : no_hands.shaped.part_labels)
    if (p == BodyPart::LeftHand) p = BodyPart::Body;
  EXPECT_THROW(body_hand_regions(no_hands), std::invalid_argument);
}

}  // namespace
}  // namespace ctrlavatar::geometry
