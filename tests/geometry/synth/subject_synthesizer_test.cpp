// The synthesizer's measurable promises on the built-in body: folds that LBS cannot explain,
// growing with the bend; garments outside the body; expression moving the face only. (The stage
// that writes subjects: tests/host/stages/synth_test.cpp; the CC0 MakeHuman body and garment:
// tests/host/cli/synth_cli_test.cpp.)
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include "geometry/mesh/mesh_distance.hpp"
#include "geometry/synth/subject_synthesizer.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/synth/garment_binding_io.hpp"
#include "geometry/io/obj_io.hpp"
#include "geometry/io/ply_io.hpp"
#include "geometry/synth/synth_motion.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using geometry::SmplxPose;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

const SynthBody* builtin() {
  static const SynthBody body = load_synth_body("");
  return &body;
}

size_t hinge(const SubjectSynthesizer& s, const std::string& name) {
  const auto b = s.pose(SmplxPose{}).bends;
  for (size_t i = 0; i < b.size(); ++i)
    if (b[i].name == name) return i;
  ADD_FAILURE() << "no hinge " << name;
  return 0;
}

}  // namespace

TEST(Synth, LbsUnexplainedDistanceGrowsWithElbowBend) {
  const SubjectSynthesizer synth(*builtin(), {}, synth_preset("tiny"), 1);
  const size_t elbow = hinge(synth, "left_elbow");
  std::vector<double> mm;
  for (double deg : {0.0, 45.0, 90.0, 120.0}) {
    SmplxPose p;
    p.body.row(17) << 0, -deg * kDeg, 0;  // left elbow (SMPL-X joint 18) flexes forward
    const SynthFrame f = synth.pose(p);
    mm.push_back(1000 * lbs_unexplained_near_hinges(synth, f)[elbow]);
    std::printf("elbow %5.1f° (measured bend %5.1f°): LBS-unexplained %.2f mm\n", deg,
                f.bends[elbow].radians / kDeg, mm.back());
  }
  EXPECT_LT(mm[0], 0.5) << "an unbent elbow is LBS";
  for (size_t i = 1; i < mm.size(); ++i)
    EXPECT_GT(mm[i], mm[i - 1] + 0.5) << "the fold must deepen with the bend";
  // The bounds docs/formats.md states (measured 4.7, 8.3, 9.3 mm).
  EXPECT_GT(mm[1], 4.0);
  EXPECT_GT(mm[2], 7.0);
  EXPECT_GT(mm[3], 8.5);
}

TEST(Synth, ExpressionMovesTheFaceOnly) {
  const SubjectSynthesizer synth(*builtin(), {}, synth_preset("tiny"), 1);
  ASSERT_NE(synth.expression_source(), "none");
  SmplxPose neutral, smiling;
  smiling.expression = Eigen::VectorXd::Constant(10, 1.0);
  const SynthFrame a = synth.pose(neutral), b = synth.pose(smiling);
  const auto& r = synth.regions();
  const double below_neck = r.height_of(r.rest_position(geometry::smplx_joint::neck)) - 0.05 * r.scale;
  double face = 0, body = 0;
  for (Eigen::Index v = 0; v < a.scan.rows(); ++v) {
    const double d = (a.scan.row(v) - b.scan.row(v)).norm();
    if (synth.surface_regions()[static_cast<size_t>(v)] == geometry::SurfaceRegion::SkinHead)
      face = std::max(face, d);
    else if (r.height_of(synth.surface().canonical.row(v).transpose()) < below_neck)
      body = std::max(body, d);
  }
  std::printf("expression: face vertices move up to %.2f mm, below the neck %.3g mm\n", 1000 * face,
              1000 * body);
  EXPECT_GT(face, 0.002);
  EXPECT_LT(body, 1e-9);
  // LBS of the canonical surface does not see it: the move is part of the unexplained residual.
  EXPECT_LT((a.lbs - b.lbs).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Synth, RestPoseIsTheCanonicalSurface) {
  const SubjectSynthesizer synth(*builtin(), {}, synth_preset("tiny"), 1);
  const SynthFrame f = synth.pose(SmplxPose{});
  EXPECT_LT((f.lbs - synth.surface().canonical).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((f.scan - synth.surface().canonical).cwiseAbs().maxCoeff(), 1e-9);
  for (const auto& b : f.bends) EXPECT_LT(b.radians, 1e-6) << b.name;
}

// The stated bound (docs/formats.md): in every frame at most 2% of the garment vertices lie inside
// the posed body beyond the body's own self-overlap (where LBS drives the body into itself: arms
// against the sides, a squat's thighs into the belly); checked on the walk's first frame (arms down)
// and the deepest squat.
TEST(Synth, GarmentsStayOutsideTheBody) {
  const SubjectSynthesizer synth(*builtin(), {}, synth_preset("tiny"), 1);
  const auto motion = builtin_motion(4, 1, builtin()->skeleton);
  for (size_t i : {0, 3}) {
    const SynthFrame f = synth.pose(motion.frames[i]);
    double legs = 0;
    for (const auto& h : f.bends)
      if (h.name.find("knee") != std::string::npos || h.name.find("hip") != std::string::npos)
        legs = std::max(legs, h.radians);
    const InsideMeasure in = garment_inside_fraction(test::context(), synth, f);
    std::printf("frame %zu: legs bent %.0f°, garment inside the body %.2f%%, body inside itself %.2f%%\n", i,
                legs / kDeg, 100 * in.garment, 100 * in.body_overlap);
    EXPECT_GE(in.garment, 0.0);
    EXPECT_LT(in.garment, 0.02 + in.body_overlap) << "frame " << i;
    EXPECT_LT(in.garment, 0.10) << "frame " << i;
  }
}

TEST(Synth, HemDrapesWithTheLegs) {
  const SubjectSynthesizer synth(*builtin(), {}, synth_preset("tiny"), 1);
  const auto& band = synth.folds().hem_band();
  size_t in_band = 0;
  for (double b : band) in_band += b > 0.5;
  ASSERT_GT(in_band, 50u) << "the top's hem must be found";
  std::vector<double> mm;
  for (double deg : {0.0, 30.0, 60.0}) {
    SmplxPose p;
    p.body.row(0) << -deg * kDeg, 0, 0;  // left hip flexes: the thigh swings forward
    const SynthFrame f = synth.pose(p);
    double moved = 0;
    for (Eigen::Index v = 0; v < f.scan.rows(); ++v)
      if (band[static_cast<size_t>(v)] > 0.5) moved = std::max(moved, (f.scan.row(v) - f.lbs.row(v)).norm());
    mm.push_back(1000 * moved);
    std::printf("left hip %2.0f°: hem band moves up to %.1f mm beyond LBS\n", deg, mm.back());
  }
  EXPECT_LT(mm[0], 1e-6);
  EXPECT_GT(mm[1], 3.0);  // measured 4.3 and 17.7 mm
  EXPECT_GT(mm[2], mm[1] + 5.0);
}

// A Z-up capture (the MHR poses) comes out Y-up: the same pose drives the body upright.
TEST(Synth, MotionFilesComeOutYUp) {
  if (test::shared_dir().empty()) GTEST_SKIP() << "needs ../shared/data";
  const auto& skel = builtin()->skeleton;
  const auto m =
      load_motion(test::shared_dir() / "data/poses/example_smplx_poses.npy", geometry::UpAxis::Z, skel);
  ASSERT_EQ(m.frames.size(), 8u);
  geometry::SmplxPoseOptions o;
  o.flat_hand_mean = true;
  for (const auto& p : m.frames) {
    EXPECT_EQ(p.frame.up, geometry::UpAxis::Y);
    const auto world = geometry::forward_kinematics(
        skel.body, geometry::local_matrices(skel.body, geometry::smplx_skeleton_pose(skel, skel.body, p, o)));
    const Eigen::Vector3d up =
        world[15].topRightCorner<3, 1>() - world[0].topRightCorner<3, 1>();  // pelvis → head
    EXPECT_GT(up.normalized().y(), 0.5) << "the body must stand, not lie";
  }
  const auto picked = pick_frames(m, 3);
  ASSERT_EQ(picked.frames.size(), 3u);
  EXPECT_TRUE(picked.frames[2].body.isApprox(m.frames[7].body));
}

// A binding belongs to the body it was made on: the MakeHuman garments do not fit the built-in body.
TEST(Synth, ForeignGarmentBindingIsRefused) {
  if (test::shared_dir().empty()) GTEST_SKIP() << "needs ../shared/data";
  std::vector<geometry::GarmentLayer> g{
      geometry::read_garment_binding(test::shared_dir() / "data/clothes/male_casualsuit02.binding.json")};
  try {
    SubjectSynthesizer s(*builtin(), g, synth_preset("tiny"), 1);
    ADD_FAILURE() << "a garment bound to 13380 vertices must not fit the built-in body";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("13380"), std::string::npos) << e.what();
  }
}

// The residual measure against an exact answer: a square grid of faces in z = 0 over [0, 1]², whose
// distance from any point is the distance to the square.
TEST(Synth, DistanceToMeshIsExactBelowTheCap) {
  const int n = 7;
  geometry::Vertices v((n + 1) * (n + 1), 3);
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j)
      v.row(i * (n + 1) + j) << static_cast<double>(i) / n, static_cast<double>(j) / n, 0;
  geometry::Triangles t(2 * n * n, 3);
  for (int i = 0, f = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const int a = i * (n + 1) + j, b = a + n + 1;
      t.row(f++) << a, b, b + 1;
      t.row(f++) << a, b + 1, a + 1;
    }
  const auto r = test::random_floats(3 * 400, 5, -0.4f, 1.4f);
  geometry::Vertices p(400, 3);
  for (int k = 0; k < 400; ++k) p.row(k) << r[3 * k], r[3 * k + 1], 0.5 * r[3 * k + 2];
  const double cap = 0.3;
  const auto d = geometry::distance_to_mesh(p, v, t, cap);
  int capped = 0;
  for (int k = 0; k < 400; ++k) {
    const double dx = std::max(0.0, std::abs(p(k, 0) - 0.5) - 0.5),
                 dy = std::max(0.0, std::abs(p(k, 1) - 0.5) - 0.5);
    const double exact = std::sqrt(dx * dx + dy * dy + p(k, 2) * p(k, 2));
    EXPECT_NEAR(d[static_cast<size_t>(k)], std::min(exact, cap), 1e-12) << "point " << k;
    capped += exact >= cap;
  }
  EXPECT_GT(capped, 10) << "some points must lie beyond the cap";
}

// Midpoint subdivision keeps the shape and the anchors: 4× the faces, each new vertex halfway and
// anchored by halves, borders still open, anchor weights summing to 1.
TEST(Synth, SubdivisionKeepsShapeAndAnchors) {
  const SubjectSynthesizer synth(*builtin(), {}, synth_preset("tiny"), 1);
  const auto& s = synth.surface();
  const geometry::ClothedSurface fine = geometry::subdivide(s, true);
  size_t garment_faces = 0;
  for (Eigen::Index f = 0; f < s.triangles.rows(); ++f)
    garment_faces += s.layer[static_cast<size_t>(s.triangles(f, 0))] != 0;
  EXPECT_EQ(static_cast<size_t>(fine.triangles.rows()),
            static_cast<size_t>(s.triangles.rows()) + 3 * garment_faces);
  EXPECT_TRUE(fine.canonical.topRows(s.canonical.rows()).isApprox(s.canonical));
  for (size_t v = 0; v < fine.vertex_count(); ++v) {
    double sum = 0;
    for (uint32_t k = fine.anchor_offsets[v]; k < fine.anchor_offsets[v + 1]; ++k)
      sum += fine.anchor_weight[k];
    ASSERT_NEAR(sum, 1.0, 1e-12) << "vertex " << v;
  }
  // The anchored rest positions of the body reproduce skin vertices exactly.
  const geometry::Vertices at_body = geometry::anchored_values(fine, synth.body().body.template_vertices);
  for (size_t v = 0; v < fine.vertex_count(); ++v)
    if (fine.layer[v] == 0) {
      ASSERT_LT((at_body.row(static_cast<Eigen::Index>(v)) - fine.canonical.row(static_cast<Eigen::Index>(v)))
                    .norm(),
                1e-12);
    }
  const auto border = geometry::border_vertices(fine.triangles, fine.vertex_count());
  size_t garment_border = 0;
  for (size_t v = 0; v < border.size(); ++v) garment_border += border[v] && fine.layer[v] != 0;
  EXPECT_GT(garment_border, 100u) << "neckline, cuffs, hem, waist and ankles stay open";
}
