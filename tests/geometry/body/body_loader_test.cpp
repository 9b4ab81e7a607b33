// The one body loader and the one motion loader: every kind of body by its name, what each kind
// carries, the errors that name the file, and a joint map checked against the rig it drives.
#include <gtest/gtest.h>

#include <fstream>

#include "geometry/body/body_loader.hpp"
#include "geometry/body/smplx_pose_schema.hpp"
#include "tests/support/fixtures.hpp"

#include <nlohmann/json.hpp>

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

std::filesystem::path write(const std::string& name, const std::string& text) {
  static const auto dir = test::temp_dir("body-loader");
  const auto path = dir / name;
  std::ofstream(path) << text;
  return path;
}

}  // namespace

TEST(BodyLoader, EveryKindByItsName) {
  REQUIRE_GEOMETRY_FIXTURES();
  const LoadedBody builtin = load_body("builtin");
  EXPECT_EQ(builtin.kind, BodyKind::Builtin);
  EXPECT_STREQ(body_kind_name(builtin.kind), "builtin");
  ASSERT_TRUE(builtin.smplx_layout());
  EXPECT_EQ(builtin.body.vertex_count(), builtin.smplx->body.vertex_count());
  EXPECT_TRUE(builtin.file.empty());
  EXPECT_EQ(load_body("").kind, BodyKind::Builtin);
  EXPECT_EQ(load_body("builtin").smplx, builtin.smplx) << "the built-in body is made once per process";

  const LoadedBody smplx = load_body(test::geometry_fixture("smplx_f64_fortran_stored.npz"));
  EXPECT_EQ(smplx.kind, BodyKind::Smplx);
  ASSERT_TRUE(smplx.smplx_layout());
  EXPECT_GT(smplx.body.vertex_count(), 0u);

  const LoadedBody rig = load_body(test::geometry_fixture("skinned.glb"));
  EXPECT_EQ(rig.kind, BodyKind::Gltf);
  EXPECT_FALSE(rig.smplx_layout());
  EXPECT_GE(rig.body.find_joint("hips"), 0);
  EXPECT_FALSE(rig.animations.empty());
  EXPECT_TRUE(rig.joint_map.empty());
}

TEST(BodyLoader, ErrorsNameTheFile) {
  REQUIRE_GEOMETRY_FIXTURES();
  test::expect_load_error([] { load_body(test::geometry_fixture("betas.npy")); }, "betas.npy", "",
                          "unknown body file type '.npy'");
  test::expect_load_error([] { load_body("/nonexistent/body.glb"); }, "body.glb", "", "does not exist");
  test::expect_load_error([] { load_body(test::geometry_fixture("broken_truncated.glb")); },
                          "broken_truncated.glb", "", "");
  BodyLoadOptions map;
  map.joint_map = write("any.joints.json", R"({"pelvis": "hips"})");
  EXPECT_THROW(load_body("builtin", map), std::invalid_argument)
      << "the built-in body is in the SMPL-X layout already";
  BodyLoadOptions beside;
  beside.joint_map_beside = true;
  EXPECT_THROW(load_body(test::geometry_fixture("skinned.glb"), beside), std::invalid_argument)
      << "no skinned.joints.json beside it";
}

TEST(BodyLoader, AJointMapIsCheckedAgainstTheRig) {
  REQUIRE_GEOMETRY_FIXTURES();
  BodyLoadOptions o;
  o.joint_map = write("good.joints.json",
                      R"({"pelvis": "hips", "spine1": "spine", "head": "head", "left_wrist": "left_wrist"})");
  const LoadedBody rig = load_body(test::geometry_fixture("skinned.glb"), o);
  ASSERT_EQ(rig.joint_map.size(), 4u);
  EXPECT_TRUE(missing_rig_joints(rig.body, rig.joint_map).empty());
  o.joint_map = write("bad.joints.json", R"({"pelvis": "hips", "neck": "neck_01", "head": "Head"})");
  test::expect_load_error(
      [&] { load_body(test::geometry_fixture("skinned.glb"), o); }, "bad.joints.json", "",
      "names rig joints that skinned.glb does not have: 'Head', 'neck_01'");  // in the map's (key) order
}

TEST(MotionLoader, PoseMotionAndBvhFiles) {
  REQUIRE_GEOMETRY_FIXTURES();
  const LoadedBody builtin = load_body("builtin");
  MotionLoadOptions z;
  z.up = UpAxis::Z;
  const SmplxMotion npy =
      load_smplx_motion(test::geometry_fixture("amass_smplh_poses.npy"), *builtin.smplx, z);
  EXPECT_EQ(npy.frames.size(), 4u);
  test::expect_load_error(
      [&] { load_smplx_motion(test::geometry_fixture("amass_smplh_poses.npy"), *builtin.smplx); },
      "amass_smplh_poses.npy", "up", "does not say");
  SmplxPose one;
  one.body(3, 0) = 0.4;
  const auto pose = write("f0001.json", smplx_pose_to_json(one).dump());
  const SmplxMotion single = load_smplx_motion(pose, *builtin.smplx, z);
  ASSERT_EQ(single.frames.size(), 1u);
  EXPECT_EQ(single.frames[0].body(3, 0), 0.4);
  const std::filesystem::path bvh = "/usr/share/assimp/models/BVH/01_01.bvh";  // Debian assimp-testmodels
  if (std::filesystem::exists(bvh)) {
    const SmplxMotion m = load_smplx_motion(bvh, *builtin.smplx);
    EXPECT_GT(m.frames.size(), 100u);
  }
  test::expect_load_error([&] { load_smplx_motion(write("x.txt", "1 2 3"), *builtin.smplx, z); }, "x.txt", "",
                          "unknown pose file type");
}
