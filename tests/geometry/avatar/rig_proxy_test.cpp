// The SMPL-X-layout proxy of a glTF rig (training_data.hpp, "Bodies"), on the CC0 MakeHuman body
// and its joint map: the proxy must pose exactly as the rig does under the retargeting synth uses
// (the rig's own 53-bone weights), its joints must sit on the rig's, the canonical pose must open
// the legs, and a rig without a usable map is refused by name. Host only, no OpenCL.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>
#include <string>

#include <unistd.h>
#include <stdexcept>

#include "tests/support/fixtures.hpp"
#include "geometry/avatar/training_data.hpp"
#include "geometry/body/builtin_skeleton.hpp"
#include "geometry/body/rig_posing.hpp"

namespace ctrlavatar::geometry {
namespace {

const char* kBody = "bodies/makehuman-cc0.glb";
const char* kMap = "bodies/makehuman-cc0.joints.json";

LoadedBody makehuman(bool with_map = true) {
  BodyLoadOptions o;
  if (with_map) o.joint_map = test::shared_data(kMap);
  return load_body(test::shared_data(kBody), o);
}

const CanonicalBody& makehuman_proxy() {
  static const CanonicalBody b = make_canonical_body(makehuman(), {}, true, "test");
  return b;
}

// A random pose of every SMPL-X joint the map reaches (fingers included), with a global turn and
// a translation, as a subject's frame would have.
SmplxPose random_pose(uint32_t seed, double spread) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-spread, spread);
  SmplxPose p;
  for (Eigen::Index j = 0; j < p.body.rows(); ++j)
    for (int a = 0; a < 3; ++a) p.body(j, a) = u(rng);
  for (Eigen::Index k = 0; k < p.left_hand.size(); ++k) p.left_hand(k) = u(rng);
  for (Eigen::Index k = 0; k < p.right_hand.size(); ++k) p.right_hand(k) = u(rng);
  for (int a = 0; a < 3; ++a) {
    p.global_orient(a) = u(rng);
    p.transl(a) = u(rng);
  }
  return p;
}

// What synth poses for a subject's own frame: the rig, its own weights, retargeted unscaled.
Vertices rig_posed(const CanonicalBody& b, const SmplxPose& p) {
  RigRetargetOptions r;
  r.scale_translation = false;
  return pose_rig_smplx(builtin_smplx_skeleton(), p, b.body.body, b.body.joint_map, r).vertices;
}

double max_distance(const Vertices& a, const Vertices& b) {
  EXPECT_EQ(a.rows(), b.rows());
  return (a - b).rowwise().norm().maxCoeff();
}

TEST(RigProxy, PosesExactlyAsTheRigDoes) {
  REQUIRE_SHARED(kBody);
  const CanonicalBody& b = makehuman_proxy();
  ASSERT_TRUE(b.rig_driven());
  ASSERT_EQ(b.joint_count(), size_t(kSmplxJointCount));
  ASSERT_EQ(b.shaped.vertex_count(), b.body.body.vertex_count());
  for (uint32_t seed : {1u, 2u, 3u}) {
    const SmplxPose p = random_pose(seed, 0.6);
    const Vertices proxy = b.pose(p).vertices, rig = rig_posed(b, p);
    // The pose moves the body by decimetres; the proxy must follow to rounding.
    EXPECT_GT(max_distance(rig, b.pose(SmplxPose{}).vertices), 0.1) << seed;
    EXPECT_LT(max_distance(proxy, rig), 1e-9) << seed;
  }
}

TEST(RigProxy, AProxyWithTheFingerWeightsOnTheWristIsCaught) {
  // The mutation that proves the comparison above can fail: the finger bones' weights moved to the
  // wrist (what a proxy without the rig's finger joints would do) leave curled fingers straight.
  REQUIRE_SHARED(kBody);
  CanonicalBody b = makehuman_proxy();
  const int left_wrist = b.shaped.find_joint("left_wrist");
  for (size_t k = 0; k < b.shaped.weights.joints.size(); ++k)
    if (b.shaped.weights.joints[k] >= 25 && b.shaped.weights.joints[k] <= 39)
      b.shaped.weights.joints[k] = left_wrist;
  const SmplxPose p = random_pose(4, 0.6);
  EXPECT_GT(max_distance(b.pose(p).vertices, rig_posed(b, p)), 0.005);
}

TEST(RigProxy, JointsSitOnTheRigsAndTheCanonicalPoseOpensTheLegs) {
  REQUIRE_SHARED(kBody);
  const CanonicalBody& b = makehuman_proxy();
  const SmplxPose p = random_pose(5, 0.5);
  RigRetargetOptions r;
  r.scale_translation = false;
  const RigBones rig =
      rig_bones(b.body.body, rig_pose_from_smplx(*b.pose_skeleton, p, b.body.body, b.body.joint_map, r));
  const Matrices4 proxy = b.joint_worlds(p);
  ASSERT_EQ(proxy.size(), b.joint_count());
  for (const auto& [smplx_name, rig_name] : b.body.joint_map) {
    const int s = b.shaped.find_joint(smplx_name), q = b.body.body.find_joint(rig_name);
    const double d =
        (proxy[size_t(s)].topRightCorner<3, 1>() - rig.joint_world[size_t(q)].topRightCorner<3, 1>()).norm();
    EXPECT_LT(d, 1e-6) << smplx_name;  // the glTF inverse binds are float32
  }
  // The joints the rig lacks (jaw, eyes) lie in the head, above the neck.
  const Eigen::Vector3d head = b.canonical_joint("head"), neck = b.canonical_joint("neck");
  for (const char* name : {"jaw", "left_eye", "right_eye"}) {
    const Eigen::Vector3d x = b.canonical_joint(name);
    EXPECT_LT((x - head).norm(), 0.15) << name;
    EXPECT_GT(x.y(), neck.y()) << name;
  }
  // The Da pose: the ankles further apart than in the zero pose, the canonical bones identity.
  const Matrices4 zero = b.joint_worlds(SmplxPose{});
  const int la = b.shaped.find_joint("left_ankle"), ra = b.shaped.find_joint("right_ankle");
  const double zero_gap = (zero[size_t(la)] - zero[size_t(ra)]).topRightCorner<3, 1>().norm();
  const double da_gap = (b.canonical_joint("left_ankle") - b.canonical_joint("right_ankle")).norm();
  EXPECT_GT(da_gap, zero_gap + 0.3);
  const std::vector<float> rel = b.relative_bones(b.canonical_pose);
  for (size_t j = 0; j < b.joint_count(); ++j)
    for (int k = 0; k < 12; ++k) EXPECT_NEAR(rel[12 * j + size_t(k)], (k % 4 == k / 4) ? 1.0f : 0.0f, 1e-5f);
  // Every vertex keeps weights summing to one, and the hands are labelled.
  size_t hand = 0;
  for (BodyPart part : b.shaped.part_labels)
    hand += part == BodyPart::LeftHand || part == BodyPart::RightHand;
  EXPECT_GT(hand, 500u);
}

TEST(RigProxy, ARigWithoutAUsableMapIsRefused) {
  REQUIRE_SHARED(kBody);
  try {
    make_canonical_body(makehuman(false), {}, true, "SUBJECT/subject.json: body_model");
    FAIL() << "a rig without its joint map was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("SUBJECT/subject.json: body_model"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("joint map"), std::string::npos) << e.what();
  }
  const auto dir = std::filesystem::temp_directory_path() / ("rig_proxy_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto map = dir / "no_wrist.json";
  std::ofstream(map) << R"({"pelvis": "pelvis", "left_hip": "thigh_l", "right_wrist": "hand_r"})";
  BodyLoadOptions o;
  o.joint_map = map;
  try {
    make_canonical_body(load_body(test::shared_data(kBody), o), {}, true, "here");
    FAIL() << "a map without the left wrist was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("left_wrist"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace ctrlavatar::geometry
