// The synthesizer on a glTF rig (the CC0 MakeHuman body, skipped without ../shared/data): one
// posing of the rig shared by `view`, `synth` and the library (geometry/body/rig_posing.hpp); the
// ground truth derived from the rig's rest by that posing; the stated bounds of docs/formats.md in
// brackets, measured here on the tiny preset, seed 1, the procedural garments.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include <nlohmann/json.hpp>

#include "geometry/body/body_loader.hpp"
#include "geometry/body/builtin_skeleton.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/body/rig_posing.hpp"
#include "geometry/body/smplx_pose_schema.hpp"
#include "geometry/synth/subject_synthesizer.hpp"
#include "geometry/synth/synth_motion.hpp"
#include "tests/support/fixtures.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using geometry::SmplxPose;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

const SynthBody* makehuman() {
  static const SynthBody body = load_synth_body(test::shared_data("bodies/makehuman-cc0.glb"));
  return &body;
}

const SubjectSynthesizer& makehuman_synth() {
  static const SubjectSynthesizer synth(*makehuman(), {}, synth_preset("tiny"), 1);
  return synth;
}

size_t hinge(const SynthFrame& f, const std::string& name) {
  for (size_t i = 0; i < f.bends.size(); ++i)
    if (f.bends[i].name == name) return i;
  ADD_FAILURE() << "no hinge " << name;
  return 0;
}

double max_distance(const geometry::Vertices& a, const geometry::Vertices& b) {
  return (a - b).rowwise().norm().maxCoeff();
}

// A pose file as synth writes it (Y-up, metres): MHR pose 2 (a Z-up capture, so transl and the root
// turn are not zero), jaw closed so that MakeHuman's mouth_open morph stays at 0 in synth's body.
std::filesystem::path pose_file() {
  const auto m = load_motion(test::shared_data("poses/example_smplx_poses.npy"), geometry::UpAxis::Z,
                             makehuman()->skeleton);
  SmplxPose p = m.frames.at(2);
  p.jaw.setZero();
  const auto file = test::temp_dir("synth-rig-posing") / "pose.json";
  std::ofstream(file) << geometry::smplx_pose_to_json(p).dump(1) << "\n";
  return file;
}

}  // namespace

// `synth` and the library pose MakeHuman the same way for one pose file (a motion made on the
// SMPL-X skeleton: its transl scaled by the bone-length ratio, once), within 0.01 mm; the old way (a
// copy re-rested at the zero pose, skinned again) is shown to be millimetres off. (`view` against
// both, which needs the stage layer: tests/host/stages/view_test.cpp, BodyView.PosesARigAsSynthDoes.)
TEST(SynthRig, SynthAndTheLibraryPoseTheRigTheSameWay) {
  REQUIRE_SHARED("bodies/makehuman-cc0.glb");
  const auto file = pose_file();
  const SynthBody& body = *makehuman();

  const SmplxPose motion_frame = load_motion(file, geometry::UpAxis::Y, body.skeleton).frames.at(0);
  const SynthFrame f = makehuman_synth().pose(body.subject_pose(motion_frame));
  const geometry::Vertices& by_synth = f.posed_body;

  const geometry::SmplxModel skeleton = geometry::builtin_smplx_skeleton();
  geometry::MotionLoadOptions y_up;
  y_up.up = geometry::UpAxis::Y;  // a subject's pose file does not say; the subject does
  const SmplxPose loaded = geometry::load_smplx_motion(file, skeleton, y_up).frames.at(0);
  const geometry::Vertices by_library =
      geometry::pose_rig_smplx(skeleton, loaded, body.body, body.joint_map, {}).vertices;

  ASSERT_EQ(by_library.rows(), 13380);
  ASSERT_EQ(by_synth.rows(), by_library.rows());
  const geometry::Vertices& by_view = by_library;  // what view draws: the same call (checked in view_test)
  const double moved = max_distance(by_library, body.body.template_vertices);
  const double synth_library = max_distance(by_synth, by_library);
  std::printf(
      "MakeHuman, MHR pose 2 (moved up to %.0f mm from rest, transl %.3f m): synth vs library %.2g mm\n",
      1000 * moved, motion_frame.transl.norm(), 1000 * synth_library);
  EXPECT_GT(moved, 0.2);
  EXPECT_GT(motion_frame.transl.norm(), 0.05) << "the pose must travel, so the transl scaling is exercised";
  EXPECT_LT(synth_library, 1e-5);
  // The scaling happens once: posing synth's subject pose with the scale again would be off.
  geometry::RigRetargetOptions scaled_again;
  const double twice = max_distance(geometry::pose_rig_smplx(skeleton, body.subject_pose(motion_frame),
                                                             body.body, body.joint_map, scaled_again)
                                        .vertices,
                                    by_view);
  EXPECT_GT(twice, 1e-4) << "transl scaled twice must move the body";
  SmplxPose z_up = motion_frame;
  z_up.frame.up = geometry::UpAxis::Z;
  EXPECT_THROW(body.subject_pose(z_up), std::invalid_argument)
      << "only a frame of the skeleton's own frame scales exactly";

  // The old way: the rig re-rested at the retargeted zero pose (template = the rig skinned there,
  // inverse binds = that pose's inverse joint matrices), then skinned again with the pose.
  geometry::RigRetargetOptions own;
  own.scale_translation = false;
  const geometry::RigBones zero = geometry::rig_bones(
      body.body, geometry::rig_pose_from_smplx(skeleton, SmplxPose{}, body.body, body.joint_map, own));
  const geometry::RigBones posed =
      geometry::rig_bones(body.body, geometry::rig_pose_from_smplx(skeleton, body.subject_pose(motion_frame),
                                                                   body.body, body.joint_map, own));
  const geometry::Vertices re_rested =
      geometry::skin_from_rest(body.body.template_vertices, body.body.weights, zero.transforms);
  geometry::Matrices4 relative(posed.joint_world.size());
  for (size_t j = 0; j < relative.size(); ++j)
    relative[j] = posed.joint_world[j] * zero.joint_world[j].inverse();
  const geometry::Vertices twice_blended = geometry::skin_from_rest(re_rested, body.body.weights, relative);
  const double old_way = max_distance(twice_blended, by_view);
  std::printf("the re-rested copy skinned again is off by up to %.1f mm (mean %.2f mm)\n", 1000 * old_way,
              1000 * (twice_blended - by_view).rowwise().norm().mean());
  EXPECT_GT(old_way, 0.005) << "the check must tell the two posings apart";
}

// The ground truth synth writes in SMPL-X's zero pose is the rig's rest surface posed there by the
// one posing: every skin vertex that sits on a body vertex is that vertex of pose_rig(zero pose);
// the zero pose bends nothing and adds no fold; the motion's transl is scaled by 1.0107 once.
TEST(SynthRig, GroundTruthIsTheRestPosedToTheZeroPose) {
  REQUIRE_SHARED("bodies/makehuman-cc0.glb");
  const SynthBody& body = *makehuman();
  const SubjectSynthesizer& synth = makehuman_synth();
  EXPECT_FALSE(body.rest_is_zero_pose());
  EXPECT_NEAR(body.translation_scale, 1.0107, 5e-5);
  const geometry::SmplxModel skeleton = geometry::builtin_smplx_skeleton();
  const geometry::Vertices zero_body =
      geometry::pose_rig_smplx(skeleton, SmplxPose{}, body.body, body.joint_map, {}).vertices;
  const auto& s = synth.surface();
  const geometry::Vertices& gt = synth.zero_pose_surface();
  ASSERT_EQ(gt.rows(), s.canonical.rows());
  size_t on_body = 0;
  double worst = 0;
  for (size_t v = 0; v < s.vertex_count(); ++v) {
    if (s.layer[v] != 0 || s.anchor_offsets[v + 1] != s.anchor_offsets[v] + 1) continue;
    const auto b = static_cast<Eigen::Index>(s.anchor_vertex[s.anchor_offsets[v]]);
    worst = std::max(worst, (gt.row(static_cast<Eigen::Index>(v)) - zero_body.row(b)).norm());
    ++on_body;
  }
  EXPECT_GT(on_body, 5000u);
  EXPECT_LT(worst, 1e-9);
  // The rest is MakeHuman's A-pose, the ground truth the T-pose: the arms moved.
  EXPECT_GT(max_distance(gt, s.canonical), 0.1);
  const SynthFrame f = synth.pose(SmplxPose{});
  EXPECT_LT(max_distance(f.lbs, gt), 1e-12);
  EXPECT_LT(max_distance(f.scan, gt), 1e-9);
  for (const auto& b : f.bends) EXPECT_LT(b.radians, 1e-6) << b.name;
}

// docs/formats.md, "Measured and stated bounds", the MakeHuman numbers in brackets.
TEST(SynthRig, MakeHumanStatedBounds) {
  REQUIRE_SHARED("bodies/makehuman-cc0.glb");
  const SubjectSynthesizer& synth = makehuman_synth();
  std::vector<double> elbow_mm;
  for (double deg : {0.0, 45.0, 90.0, 120.0}) {
    SmplxPose p;
    p.body.row(17) << 0, -deg * kDeg, 0;  // left elbow flexes forward
    const SynthFrame f = synth.pose(p);
    const size_t h = hinge(f, "left_elbow");
    elbow_mm.push_back(1000 * lbs_unexplained_near_hinges(synth, f)[h]);
    std::printf("MakeHuman elbow %5.1f° (measured bend %5.1f°): LBS-unexplained %.2f mm\n", deg,
                f.bends[h].radians / kDeg, elbow_mm.back());
  }
  EXPECT_LT(elbow_mm[0], 0.5);
  for (size_t i = 1; i < elbow_mm.size(); ++i) EXPECT_GT(elbow_mm[i], elbow_mm[i - 1] + 0.5);
  EXPECT_GT(elbow_mm[1], 4.0);
  EXPECT_GT(elbow_mm[2], 6.0);
  EXPECT_GT(elbow_mm[3], 8.5);

  const auto& band = synth.folds().hem_band();
  std::vector<double> hem_mm;
  for (double deg : {0.0, 30.0, 60.0}) {
    SmplxPose p;
    p.body.row(0) << -deg * kDeg, 0, 0;  // left hip flexes
    const SynthFrame f = synth.pose(p);
    double moved = 0;
    for (Eigen::Index v = 0; v < f.scan.rows(); ++v)
      if (band[static_cast<size_t>(v)] > 0.5) moved = std::max(moved, (f.scan.row(v) - f.lbs.row(v)).norm());
    hem_mm.push_back(1000 * moved);
    std::printf("MakeHuman left hip %2.0f°: hem band moves up to %.1f mm beyond LBS\n", deg, hem_mm.back());
  }
  EXPECT_LT(hem_mm[0], 1e-6);
  EXPECT_GT(hem_mm[1], 3.0);
  EXPECT_GT(hem_mm[2], hem_mm[1] + 5.0);

  // Garments inside the posed body, every frame of the tiny sequence.
  const auto motion = builtin_motion(4, 1, makehuman()->skeleton);
  for (size_t i = 0; i < motion.frames.size(); ++i) {
    const SynthFrame f = synth.pose(makehuman()->subject_pose(motion.frames[i]));
    const InsideMeasure in = garment_inside_fraction(test::context(), synth, f);
    std::printf("MakeHuman frame %zu: garment inside the body %.2f%%, body inside itself %.2f%%\n", i,
                100 * in.garment, 100 * in.body_overlap);
    EXPECT_LT(in.garment, 0.02 + in.body_overlap) << "frame " << i;
    EXPECT_LT(in.garment, 0.10) << "frame " << i;
  }
}
