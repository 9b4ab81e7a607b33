// `ctrlavatar export` as a library call: the built-in body playing a smooth motion (with an
// expression, which only morph targets can carry) plus a synthetic pose-dependent bulge. The
// written glb is read back by the project's own glTF body loader (an independent player) and posed
// by the body model's posing (kinematics.hpp), and both must agree with our glTF player and with
// the runtime within the stated distance.
#include <gtest/gtest.h>

#include "geometry/body/body_loader.hpp"
#include "geometry/body/gltf_skin.hpp"
#include "geometry/body/kinematics.hpp"
#include "host/stages/export.hpp"
#include "tests/host/stages/export_fixture.hpp"
#include "tests/support/fixtures.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

double max_distance(const Vertices& a, const Vertices& b) { return (a - b).rowwise().norm().maxCoeff(); }

const BodyExport& walk_export() {
  static const BodyExport e = [] {
    ExportRequest r;
    r.body = "builtin";
    r.motion = test::write_export_motion(test::temp_dir("export-motion"));
    r.synthetic_offsets = test::synthetic_bulge;
    return prepare_body_export(r);
  }();
  return e;
}

}  // namespace

TEST(Export, MeetsTheToleranceWithAtMostEightMorphs) {
  const BodyExport& b = walk_export();
  const ExportReport& rep = b.report;
  EXPECT_EQ(rep.joints, 55u);
  EXPECT_EQ(rep.frames, 24u);
  EXPECT_EQ(rep.fps, 30.0);
  EXPECT_GT(rep.offset_max, 0.01);  // the expression and the bulge need morphs
  ASSERT_GE(rep.levels.size(), 2u);
  EXPECT_EQ(rep.levels[0].targets, 0u);
  // Without morphs the export misses the expression and the bulge by centimetres.
  EXPECT_GT(rep.levels[0].posed_max, 0.01);
  ASSERT_TRUE(rep.met_tolerance) << rep.summary;
  const auto& chosen = rep.levels[rep.chosen];
  EXPECT_LE(chosen.posed_mean, 1e-3);
  EXPECT_LE(chosen.posed_max, 5e-3);
  for (size_t l = 0; l < rep.chosen; ++l)
    EXPECT_TRUE(rep.levels[l].posed_mean > 1e-3 || rep.levels[l].posed_max > 5e-3) << "K not the smallest";
  EXPECT_LE(b.glb.morph_count(), 8u);
  EXPECT_EQ(b.glb.morph_count(), chosen.targets);
  EXPECT_GE(b.glb.morph_weights.minCoeff(), 0.0);
  EXPECT_LE(b.glb.morph_weights.maxCoeff(), 1.0);
  // The truncation is reported and small on average (a few armpit vertices carry most of it).
  EXPECT_GT(rep.truncation_max, 0.0);
  EXPECT_LT(rep.truncation_mean, 1e-3);
  // Our player reproduces the report's numbers.
  double worst = 0;
  for (size_t f = 0; f < rep.frames; ++f)
    worst = std::max(worst, max_distance(pose_gltf_like(b.glb, f), b.runtime[f]));
  EXPECT_NEAR(worst, chosen.posed_max, 1e-12);
  std::cout << rep.summary << '\n';
}

TEST(Export, AnIndependentReaderPlaysTheFileBackAsOurPlayerDoes) {
  const BodyExport& b = walk_export();
  const auto path = test::temp_dir("export-glb") / "walk.glb";
  write_glb(path, b.glb);
  // load_gltf_skin: our reader of third-party rigs; its SkeletonAnimation samples the channels, and
  // the morph weights of a frame are applied as shape coefficients before the body's own LBS.
  const GltfSkinnedModel m = load_gltf_skin(path);
  ASSERT_EQ(m.animations.size(), 1u);
  EXPECT_EQ(m.body.joint_count(), 55u);
  EXPECT_EQ(m.body.joints[0].name, "pelvis");
  EXPECT_EQ(m.body.shape.count(), b.glb.morph_count());
  EXPECT_EQ(m.body.weights.max_influences(), 4u);
  const auto& rep = b.report;
  for (size_t f : {size_t(0), size_t(7), size_t(23)}) {
    const double t = static_cast<double>(f) / rep.fps;
    BodyModel at = m.body;
    at.template_vertices =
        apply_blend_shapes(m.body.template_vertices, m.body.shape,
                           b.glb.morph_weights.row(static_cast<Eigen::Index>(f)).transpose());
    const PosedBody posed = pose_body(at, m.animations[0].sample(m.body, t));
    const Vertices ours = pose_gltf_like(b.glb, f);
    EXPECT_LT(max_distance(posed.vertices, ours), 2e-6) << "frame " << f;  // float storage, two evaluators
    EXPECT_LE(max_distance(posed.vertices, b.runtime[f]), rep.levels[rep.chosen].posed_max + 2e-6)
        << "frame " << f;
  }
}

TEST(Export, RestPoseAndDecimation) {
  // No motion: one frame at rest, where every skinning transform is the identity: nothing to
  // correct, no morphs, and the played-back mesh is the rest mesh.
  ExportRequest r;
  r.body = "builtin";
  r.max_vertices = 3000;
  r.out = test::temp_dir("export-rest") / "rest.glb";
  const ExportReport rep = export_body_glb(r);
  EXPECT_TRUE(rep.decimated);
  EXPECT_LE(rep.vertices, 3000u);
  EXPECT_GT(rep.vertices, 2500u);
  EXPECT_EQ(rep.frames, 1u);
  EXPECT_EQ(rep.levels.size(), 1u);
  EXPECT_LT(rep.levels[0].posed_max, 1e-6);
  EXPECT_LT(rep.truncation_max, 1e-12);
  const GltfSkinnedModel m = load_gltf_skin(r.out);
  EXPECT_EQ(m.body.vertex_count(), rep.vertices);
  EXPECT_EQ(m.body.shape.count(), 0u);
}

TEST(Export, RefusesWhatItCannotExport) {
  ExportRequest r;
  r.body = "builtin";
  EXPECT_THROW(export_body_glb(r), std::invalid_argument);  // no --out
  const auto dir = test::temp_dir("export-bad");
  r.out = dir / "x.glb";
  r.body = dir / "missing.npz";
  EXPECT_ANY_THROW(export_body_glb(r));
  EXPECT_FALSE(std::filesystem::exists(r.out));
}

TEST(Export, SmplxBodyPoseCorrectivesBecomeMorphs) {
  REQUIRE_GEOMETRY_FIXTURES();
  // An SMPL-X-layout model file (random posedirs): the pose correctives are offsets the skeleton
  // cannot carry, so they go into the morph targets, and the played-back file follows pose_smplx.
  ExportRequest r;
  r.body = test::geometry_fixture("smplx_f64_fortran_stored.npz");
  r.motion = test::geometry_fixture("amass_smplx.json");
  const BodyExport b = prepare_body_export(r);
  EXPECT_EQ(b.report.vertices, 110u);
  EXPECT_GT(b.report.offset_max, 0.0);
  ASSERT_GE(b.report.levels.size(), 2u);
  const auto& chosen = b.report.levels[b.report.chosen];
  EXPECT_LT(chosen.posed_max, b.report.levels[0].posed_max);
  EXPECT_LE(b.glb.morph_count(), 8u);
  for (size_t f = 0; f < b.report.frames; ++f)
    EXPECT_LE(max_distance(pose_gltf_like(b.glb, f), b.runtime[f]), chosen.posed_max + 1e-12);
}
