// `ctrlavatar view` as a library call: every kind of body and pose file, and the errors it names.
#include <gtest/gtest.h>

#include <fstream>

#include <nlohmann/json.hpp>

#include "geometry/body/body_loader.hpp"
#include "geometry/body/builtin_skeleton.hpp"
#include "geometry/body/rig_posing.hpp"
#include "geometry/body/smplx_pose_schema.hpp"
#include "geometry/synth/subject_synthesizer.hpp"
#include "geometry/synth/synth_motion.hpp"
#include "host/stages/view.hpp"
#include "tests/support/fixtures.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

TEST(BodyView, EveryKindOfRequest) {
  REQUIRE_GEOMETRY_FIXTURES();
  BodyViewRequest r;
  r.image.width = 200;
  r.image.height = 150;
  // SMPL-X fixture at rest and posed from .npy (needs the frame), .json and .bvh.
  r.body = test::geometry_fixture("smplx_f64_fortran_stored.npz");
  const BodyView rest = render_body_view(r);
  EXPECT_NE(rest.summary.find("110 vertices), rest pose"), std::string::npos) << rest.summary;
  r.pose = test::geometry_fixture("amass_smplh_poses.npy");
  r.frame = 2;
  test::expect_load_error([&] { render_body_view(r); }, "amass_smplh_poses.npy", "up", "does not say");
  r.pose_up = UpAxis::Z;
  const BodyView posed = render_body_view(r);
  EXPECT_NE(posed.image.rgb, rest.image.rgb);
  r.frame = 4;
  test::expect_load_error([&] { render_body_view(r); }, "amass_smplh_poses.npy", "frame",
                          "frame 4 requested, the file has 4");
  r.frame = 0;
  r.pose = test::geometry_fixture("amass_smplx.json");
  EXPECT_NO_THROW(render_body_view(r));
  if (std::filesystem::exists("/usr/share/assimp/models/BVH/01_01.bvh")) {
    r.pose = "/usr/share/assimp/models/BVH/01_01.bvh";
    r.frame = 100;
    EXPECT_NE(render_body_view(r).summary.find("01_01.bvh frame 100"), std::string::npos);
  }
  // glTF: rest, its own animation, and a refused SMPL-X pose.
  r = BodyViewRequest{};
  r.image.width = 200;
  r.image.height = 150;
  r.body = test::geometry_fixture("skinned.glb");
  EXPECT_NE(render_body_view(r).summary.find("body (18 vertices), rest pose"), std::string::npos);
  r.animation_time = 0.9;
  EXPECT_NE(render_body_view(r).summary.find("wave at 0.9"), std::string::npos);
  r.pose = test::geometry_fixture("amass_smplx.json");
  EXPECT_THROW(render_body_view(r), std::invalid_argument);  // no joint map
  r = BodyViewRequest{};
  r.body = test::geometry_fixture("betas.npy");
  test::expect_load_error([&] { render_body_view(r); }, "betas.npy", "", "unknown body file type '.npy'");
}

TEST(BodyView, SmplxPosesOnTheMakeHumanRig) {
  REQUIRE_SHARED("bodies/makehuman-cc0.glb");
  BodyViewRequest r;
  r.image.width = 300;
  r.image.height = 200;
  r.body = test::shared_data("bodies/makehuman-cc0.glb");
  r.pose = test::shared_data("poses/example_smplx_poses.npy");
  r.pose_up = UpAxis::Z;
  r.frame = 3;
  r.joint_map = test::shared_data("bodies/makehuman-cc0.joints.json");
  const BodyView v = render_body_view(r);
  EXPECT_NE(v.summary.find("example_smplx_poses.npy frame 3 through makehuman-cc0.joints.json"),
            std::string::npos)
      << v.summary;
  r.pose.clear();
  EXPECT_NE(render_body_view(r).image.rgb, v.image.rgb);  // the pose changed the picture
}

// A subject's own pose file (poses/fNNNN.json, as synth writes it) is a one-frame motion; its up
// axis comes from the caller (the subject's, or --up), and the pose moves the body.
TEST(BodyView, ASubjectPoseFileIsAOneFrameMotion) {
  SmplxPose pose;
  pose.body(17, 2) = 1.2;  // right elbow
  pose.transl = Eigen::Vector3d(0.1, 0, 0);
  const auto path = test::temp_dir("view-pose") / "f0000.json";
  std::ofstream(path) << smplx_pose_to_json(pose).dump(1);
  BodyViewRequest r;
  r.body = "builtin";
  r.pose = path;
  test::expect_load_error([&] { render_body_view(r); }, "f0000.json", "up", "does not say");
  r.pose_up = UpAxis::Y;
  const BodyView posed = render_body_view(r);
  EXPECT_NE(posed.summary.find("f0000.json frame 0"), std::string::npos) << posed.summary;
  r.pose.clear();
  EXPECT_NE(render_body_view(r).image.rgb, posed.image.rgb) << "the pose changed nothing";
  r.pose = path;
  r.frame = 1;
  test::expect_load_error([&] { render_body_view(r); }, "f0000.json", "frame", "the file has 1");
}

// One posing of a glTF rig (geometry/body/rig_posing.hpp): for the same pose file `view`, `synth`
// and the library pose MakeHuman the same way within 0.01 mm. The file is a motion made on the
// SMPL-X skeleton (transl scaled by the bone-length ratio); synth's own pose of it (poses/fNNNN.json,
// transl in the rig's metres) drawn with scale_translation off gives the same body again.
TEST(BodyView, PosesARigAsSynthDoes) {
  REQUIRE_SHARED("bodies/makehuman-cc0.glb");
  const SynthBody body = load_synth_body(test::shared_data("bodies/makehuman-cc0.glb"));
  const SubjectSynthesizer synth(body, {}, synth_preset("tiny"), 1);
  // MHR pose 2 (a Z-up capture: transl and the root turn are not zero) as synth writes poses (Y-up),
  // the jaw closed so that MakeHuman's mouth_open morph stays at 0 in synth's body.
  SmplxPose p =
      load_motion(test::shared_data("poses/example_smplx_poses.npy"), UpAxis::Z, body.skeleton).frames.at(2);
  p.jaw.setZero();
  const auto dir = test::temp_dir("view-rig");
  std::ofstream(dir / "motion.json") << smplx_pose_to_json(p).dump(1);
  const SmplxPose own =
      body.subject_pose(load_motion(dir / "motion.json", UpAxis::Y, body.skeleton).frames.at(0));
  std::ofstream(dir / "f0000.json") << smplx_pose_to_json(own).dump(1);

  BodyViewRequest r;
  r.body = test::shared_data("bodies/makehuman-cc0.glb");
  r.joint_map = test::shared_data("bodies/makehuman-cc0.joints.json");
  r.pose = dir / "motion.json";
  r.pose_up = UpAxis::Y;
  r.image.width = 64;
  r.image.height = 48;
  const Vertices by_view = render_body_view(r).vertices;
  const Vertices by_synth = synth.pose(own).posed_body;
  MotionLoadOptions y_up;
  y_up.up = UpAxis::Y;
  const SmplxModel skeleton = builtin_smplx_skeleton();
  const Vertices by_library =
      pose_rig_smplx(skeleton, load_smplx_motion(dir / "motion.json", skeleton, y_up).frames.at(0), body.body,
                     body.joint_map, {})
          .vertices;
  r.pose = dir / "f0000.json";
  r.scale_translation = false;  // the subject's own pose
  const Vertices by_view_own = render_body_view(r).vertices;
  r.scale_translation = true;
  const Vertices scaled_twice = render_body_view(r).vertices;

  ASSERT_EQ(by_view.rows(), 13380);
  ASSERT_EQ(by_synth.rows(), by_view.rows());
  auto max_mm = [](const Vertices& a, const Vertices& b) {
    return 1000 * (a - b).rowwise().norm().maxCoeff();
  };
  std::printf(
      "MakeHuman, MHR pose 2: view vs synth %.2g mm, view vs library %.2g mm, view of synth's pose file vs "
      "synth %.2g mm; "
      "that file with its transl scaled again: %.1f mm off\n",
      max_mm(by_view, by_synth), max_mm(by_view, by_library), max_mm(by_view_own, by_synth),
      max_mm(scaled_twice, by_synth));
  EXPECT_GT(max_mm(by_view, body.body.template_vertices), 200.0) << "the pose must move the body";
  EXPECT_LT(max_mm(by_view, by_synth), 0.01);
  EXPECT_LT(max_mm(by_view, by_library), 0.01);
  EXPECT_LT(max_mm(by_view_own, by_synth), 0.01);
  EXPECT_GT(max_mm(scaled_twice, by_synth), 1.0) << "transl scaled twice must move the body";
}
