// Pose and motion readers: the MHR example poses (.npy and .json), AMASS-style .npz (SMPL-X and
// SMPL-H), SMPL-X parameter .npz and JSON, generic per-joint JSON; frames and broken files.
#include <gtest/gtest.h>

#include <fstream>

#include "geometry/io/npy.hpp"
#include "geometry/io/npz.hpp"
#include "geometry/body/pose_io.hpp"
#include "geometry/body/rotation.hpp"
#include "tests/support/fixtures.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

void expect_same_pose(const SmplxPose& a, const SmplxPose& b, double tol) {
  EXPECT_LE((a.global_orient - b.global_orient).norm(), tol);
  EXPECT_LE((a.body - b.body).cwiseAbs().maxCoeff(), tol);
  EXPECT_LE((a.jaw - b.jaw).norm(), tol);
  EXPECT_LE((a.left_eye - b.left_eye).norm() + (a.right_eye - b.right_eye).norm(), tol);
  ASSERT_EQ(a.left_hand.size(), b.left_hand.size());
  EXPECT_LE((a.left_hand - b.left_hand).cwiseAbs().maxCoeff(), tol);
  EXPECT_LE((a.right_hand - b.right_hand).cwiseAbs().maxCoeff(), tol);
  EXPECT_LE((a.transl - b.transl).norm(), tol);
  EXPECT_EQ(a.hands_pca, b.hands_pca);
  EXPECT_EQ(a.frame.up, b.frame.up);
}

// The 165 full-pose values, rounded to float32 (the example JSON holds the shortest decimal
// that reads back to the .npy's float32, so the two agree exactly at float precision).
std::vector<float> full_pose_f32(const SmplxPose& p) {
  std::vector<float> v;
  auto add = [&](const auto& m) {
    for (Eigen::Index i = 0; i < m.size(); ++i) v.push_back(static_cast<float>(m.data()[i]));
  };
  add(p.global_orient);
  add(p.body);
  add(p.jaw);
  add(p.left_eye);
  add(p.right_eye);
  add(p.left_hand);
  add(p.right_hand);
  return v;
}

std::filesystem::path write(const std::string& name, const std::string& text) {
  static const auto dir = test::temp_dir("pose-io");
  const auto p = dir / name;
  std::ofstream(p) << text;
  return p;
}

}  // namespace

TEST(PoseIo, ExamplePosesNpyAndJsonAgreeBitForBit) {
  REQUIRE_SHARED("poses/example_smplx_poses.npy");
  MotionReadOptions z;
  z.up = UpAxis::Z;
  const SmplxMotion npy = read_smplx_motion(test::shared_data("poses/example_smplx_poses.npy"), z);
  const SmplxMotion json = read_smplx_motion(test::shared_data("poses/example_smplx_poses.json"), z);
  ASSERT_EQ(npy.frames.size(), 8u);
  ASSERT_EQ(json.frames.size(), 8u);
  for (size_t f = 0; f < 8; ++f) {
    EXPECT_EQ(full_pose_f32(npy.frames[f]), full_pose_f32(json.frames[f])) << f;
    EXPECT_EQ(full_pose_f32(npy.frames[f]).size(), 165u);
    EXPECT_EQ(npy.frames[f].frame.up, UpAxis::Z);
  }
  // Spot values from the file: frame 0 global_orient ≈ (1.7001663, 0.1067276, 0.14347076).
  EXPECT_FLOAT_EQ(static_cast<float>(npy.frames[0].global_orient.x()), 1.7001663f);
  EXPECT_FLOAT_EQ(static_cast<float>(npy.frames[7].global_orient.z()), -0.05346564f);
  for (const auto& p : npy.frames) {
    EXPECT_EQ(p.left_eye, Eigen::Vector3d::Zero());
    EXPECT_LT(p.jaw.cwiseAbs().maxCoeff(), 0.1);
    // Z-up capture: the root rotation stands the Y-up body up along +Z; after the explicit frame
    // change to Y-up it stands along +Y (within ~0.2 rad of upright).
    const Eigen::Matrix3d r = rodrigues(p.global_orient);
    EXPECT_GT((r * Eigen::Vector3d::UnitY()).z(), 0.95);
    const Eigen::Matrix3d upright = up_axis_change(p.frame.up, UpAxis::Y) * r;
    EXPECT_GT((upright * Eigen::Vector3d::UnitY()).y(), 0.95);
  }
  // The .npy says nothing about its frame: refusing to guess.
  test::expect_load_error([] { read_smplx_motion(test::shared_data("poses/example_smplx_poses.npy")); },
                          "example_smplx_poses.npy", "up", "does not say whether it is Y-up or Z-up");
}

TEST(PoseIo, AmassSmplxNpzAndJson) {
  REQUIRE_GEOMETRY_FIXTURES();
  const SmplxMotion npz = read_smplx_motion(test::geometry_fixture("amass_smplx.npz"));
  const SmplxMotion json = read_smplx_motion(test::geometry_fixture("amass_smplx.json"));
  ASSERT_EQ(npz.frames.size(), 5u);
  ASSERT_EQ(json.frames.size(), 5u);
  EXPECT_EQ(npz.fps, 120.0);
  EXPECT_EQ(json.fps, 120.0);
  EXPECT_EQ(npz.frames[0].frame.up, UpAxis::Z);  // AMASS convention
  EXPECT_EQ(npz.frames[0].betas.size(), 16);
  for (size_t f = 0; f < 5; ++f) {
    expect_same_pose(npz.frames[f], json.frames[f], 1e-15);
    EXPECT_LT((npz.frames[f].betas - json.frames[f].betas).norm(), 1e-15);
  }
  // Against the raw array: frame 3, joint 5 (body row 4), and the hands' last values.
  const NpyArray raw = [] {
    const NpzArchive a(test::geometry_fixture("amass_smplx.npz"));
    return a.read("poses");
  }();
  EXPECT_EQ(npz.frames[3].body(4, 1), raw.flat(3 * 165 + 15 + 1));
  EXPECT_EQ(npz.frames[4].right_hand(44), raw.flat(4 * 165 + 164));
  EXPECT_EQ(npz.frames[4].jaw.x(), raw.flat(4 * 165 + 66));
  MotionReadOptions y;
  y.up = UpAxis::Y;
  test::expect_load_error([&] { read_smplx_motion(test::geometry_fixture("amass_smplx.npz"), y); },
                          "amass_smplx.npz", "up", "the file is Z-up but the caller says Y-up");
}

TEST(PoseIo, AmassSmplhHasNoJawOrEyes) {
  REQUIRE_GEOMETRY_FIXTURES();
  const SmplxMotion m = read_smplx_motion(test::geometry_fixture("amass_smplh.npz"));
  ASSERT_EQ(m.frames.size(), 4u);
  EXPECT_EQ(m.fps, 60.0);  // the older key name, mocap_framerate
  const NpyArray raw = read_npy(test::geometry_fixture("amass_smplh_poses.npy"));
  for (size_t f = 0; f < 4; ++f) {
    const SmplxPose& p = m.frames[f];
    EXPECT_EQ(p.jaw, Eigen::Vector3d::Zero());
    EXPECT_EQ(p.body(20, 2), raw.flat(f * 156 + 65));  // right wrist z
    EXPECT_EQ(p.left_hand(0), raw.flat(f * 156 + 66));
    EXPECT_EQ(p.right_hand(44), raw.flat(f * 156 + 155));
  }
  MotionReadOptions z;
  z.up = UpAxis::Z;
  const SmplxMotion from_npy = read_smplx_motion(test::geometry_fixture("amass_smplh_poses.npy"), z);
  for (size_t f = 0; f < 4; ++f) expect_same_pose(from_npy.frames[f], m.frames[f], 0.0);
}

TEST(PoseIo, SmplxParameterNpzAndFramesJson) {
  REQUIRE_GEOMETRY_FIXTURES();
  MotionReadOptions y;
  y.up = UpAxis::Y;
  const SmplxMotion npz = read_smplx_motion(test::geometry_fixture("smplx_params.npz"), y);
  const SmplxMotion json = read_smplx_motion(test::geometry_fixture("smplx_params.json"));
  ASSERT_EQ(npz.frames.size(), 3u);
  ASSERT_EQ(json.frames.size(), 3u);
  EXPECT_EQ(json.fps, 30.0);
  for (size_t f = 0; f < 3; ++f) {
    SCOPED_TRACE(f);
    expect_same_pose(npz.frames[f], json.frames[f], 1e-15);
    EXPECT_TRUE(npz.frames[f].hands_pca);
    EXPECT_EQ(npz.frames[f].left_hand.size(), 12);
    EXPECT_EQ(npz.frames[f].expression.size(), 10);
    EXPECT_LT((npz.frames[f].betas - json.frames[f].betas).norm(), 1e-15);
    EXPECT_EQ(npz.frames[f].jaw, npz.frames[0].jaw);  // one row broadcast to every frame
  }
  test::expect_load_error([] { read_smplx_motion(test::geometry_fixture("smplx_params.npz")); },
                          "smplx_params.npz", "up", "does not say");
}

TEST(PoseIo, BrokenMotionFiles) {
  REQUIRE_GEOMETRY_FIXTURES();
  auto load = [](const char* f) { return [f] { read_smplx_motion(test::geometry_fixture(f)); }; };
  test::expect_load_error(load("broken_amass_nan.npz"), "broken_amass_nan.npz", "poses",
                          "frame 2, value 7 is not finite");
  test::expect_load_error(load("broken_amass_width.npz"), "broken_amass_width.npz", "poses",
                          "100 values per frame, expected 165 or 156");
  test::expect_load_error(load("broken_amass_trans.npz"), "broken_amass_trans.npz", "trans",
                          "3 frames, poses has 5");
  MotionReadOptions y;
  y.up = UpAxis::Y;
  test::expect_load_error(
      [&] { read_smplx_motion(test::geometry_fixture("broken_params_mixed_hands.npz"), y); },
      "broken_params_mixed_hands.npz", "right_hand_pose", "one hand is PCA and the other axis-angle");
  test::expect_load_error(
      [] { read_smplx_motion(write("a.json", "{\"up\": \"Y\", \"poses\": [[1, 2], [3]]}")); }, "a.json",
      "poses", "frame 1 has 1 values, frame 0 has 2");
  test::expect_load_error(
      [] { read_smplx_motion(write("b.json", "{\"up\": \"Y\", \"poses\": [[1, 2, null]]}")); }, "b.json",
      "poses", "frame 0, value 2 is null, not a number");
  test::expect_load_error([] { read_smplx_motion(write("c.json", "{\"up\": \"X\", \"poses\": [1]}")); },
                          "c.json", "up", "must be \"Y\" or \"Z\"");
  test::expect_load_error([] { read_smplx_motion(write("d.json", "{\"up\": \"Y\", \"poses\": [1,")); },
                          "d.json", "", "invalid JSON");
  test::expect_load_error([] { read_smplx_motion(write("e.json", "{\"up\": \"Y\"}")); }, "e.json", "poses",
                          "missing key");
  test::expect_load_error(
      [] { read_smplx_motion(write("f.json", "{\"up\": \"Y\", \"frames\": [{\"bodypose\": [0]}]}")); },
      "f.json", "frames[0].bodypose", "unknown SMPL-X parameter");
  test::expect_load_error(
      [] { read_smplx_motion(write("g.json", "{\"up\": \"Y\", \"frames\": [{\"body_pose\": [0, 1]}]}")); },
      "g.json", "frames[0].body_pose", "has 2 values; expected 63");
  test::expect_load_error(
      [] {
        read_smplx_motion(
            write("h.json", "{\"up\": \"Y\", \"poses\": [[0, 1, 2]], \"layout\": {\"body_pose\": [0, 5]}}"));
      },
      "h.json", "layout.body_pose", "outside the 3 values");
  test::expect_load_error([] { read_smplx_motion(write("i.bvh", "")); }, "i.bvh", "",
                          "unknown pose file type '.bvh'");
}

TEST(PoseIo, GenericPerJointPose) {
  const auto path = write("generic.json", R"({"up": "Z", "metres_per_unit": 0.01,
      "joints": {"elbow": {"axis_angle": [0, 0, 1.5707963267948966]},
                 "root": {"rotation": [0, 0, 0, 2], "translation": [0, 0, 100]}}})");
  const GenericPose g = read_generic_pose_json(path);
  EXPECT_EQ(g.frame.up, UpAxis::Z);
  ASSERT_EQ(g.joints.size(), 2u);
  BodyModel b;
  b.name = "arm";
  b.joints.resize(2);
  b.joints[0].name = "root";
  b.joints[1].name = "elbow";
  b.joints[1].parent = 0;
  const SkeletonPose sp = to_skeleton_pose(g, b, path.string());
  EXPECT_TRUE(sp.rotation[0]->isIdentity(1e-15));  // normalised quaternion
  EXPECT_LT((*sp.rotation[1] * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY()).norm(), 1e-15);
  EXPECT_LT((*sp.translation[0] - Eigen::Vector3d(0, 0, 1)).norm(), 1e-15);  // centimetres → metres
  const Eigen::Matrix3d r = sp.world.topLeftCorner<3, 3>();
  EXPECT_TRUE(r.isApprox(up_axis_change(UpAxis::Z, UpAxis::Y)));
  b.joints[1].name = "forearm";
  test::expect_load_error([&] { to_skeleton_pose(g, b, path.string()); }, "generic.json", "joints.elbow",
                          "has no joint of that name");
  test::expect_load_error([] { read_generic_pose_json(write("g1.json", R"({"joints": {}})")); }, "g1.json",
                          "up", "must be stated");
  test::expect_load_error(
      [] {
        read_generic_pose_json(write("g2.json", R"({"up": "Y", "joints": {"a": {"rotation": [0, 0, 0]}}})"));
      },
      "g2.json", "joints.a.rotation", "expected 4 numbers");
  test::expect_load_error(
      [] {
        read_generic_pose_json(
            write("g3.json", R"({"up": "Y", "joints": {"a": {"rotation": [0, 0, 0, 0]}}})"));
      },
      "g3.json", "joints.a.rotation", "zero length");
}
