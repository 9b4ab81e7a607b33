// Device forward kinematics against the float64 host reference (geometry/body/kinematics.hpp).
#include <gtest/gtest.h>

#include <random>

#include "geometry/deform/device_kinematics.hpp"
#include "geometry/body/gltf_skin.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/deform/lbs.hpp"
#include "geometry/body/rotation.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

// A random rig whose joints are not stored parents-first, with rest rotations and scales.
BodyModel random_rig(size_t J, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  BodyModel m;
  m.name = "random rig";
  m.joints.resize(J);
  // joint 0 is the root; the others hang off a joint created earlier in a shuffled order
  std::vector<int> creation(J);
  for (size_t j = 0; j < J; ++j) creation[j] = int(j);
  std::shuffle(creation.begin() + 1, creation.end(), rng);
  for (size_t q = 1; q < J; ++q) m.joints[size_t(creation[q])].parent = creation[size_t(rng() % q)];
  m.joints[size_t(creation[0])].parent = -1;
  for (auto& j : m.joints) {
    j.rest.translation = Eigen::Vector3d(u(rng), u(rng), u(rng)) * 0.3;
    j.rest.rotation = Eigen::Quaterniond(
        Eigen::AngleAxisd(u(rng) * 2, Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized()));
    j.rest.scale = Eigen::Vector3d(1 + 0.2 * u(rng), 1 + 0.2 * u(rng), 1 + 0.2 * u(rng));
  }
  m.joints[size_t(creation[0])].root_frame.block<3, 1>(0, 3) = Eigen::Vector3d(0.1, -0.2, 0.3);
  const auto world = forward_kinematics(m, local_matrices(m, SkeletonPose::rest(J)));
  for (size_t j = 0; j < J; ++j) m.joints[j].inverse_bind = world[j].inverse();
  return m;
}

TEST(DeviceKinematics, MatchesTheHostReferenceOnARandomRig) {
  auto& ctx = test::context();
  const size_t J = 13, poses = 5;
  const auto m = random_rig(J, 11);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-1.2f, 1.2f);
  std::vector<float> aa(poses * J * 3), world(poses * 12);
  for (auto& v : aa) v = u(rng);
  for (size_t j = 0; j < 3; ++j)
    aa[3 * j + 0] = aa[3 * j + 1] = aa[3 * j + 2] = 1e-5f * float(j);  // near zero
  for (size_t b = 0; b < poses; ++b) {
    Eigen::Matrix4d w = Eigen::Matrix4d::Identity();
    w.block<3, 3>(0, 0) = rodrigues(Eigen::Vector3d(0.3 * b, -0.2, 0.1));
    w.block<3, 1>(0, 3) = Eigen::Vector3d(0.5, 0.0, -0.25 * b);
    to_affine12(w, &world[12 * b]);
  }
  DeviceSkeleton skel(ctx, m);
  ocl::Buffer<float> d_aa(ctx, aa, "aa"), d_world(ctx, world, "world"), T(ctx, poses * J * 12, "T"),
      JW(ctx, poses * J * 12, "JW");
  T.poison(ctx.queue());
  JW.poison(ctx.queue());
  skel.skinning_transforms(d_aa, d_world, poses, T, JW);
  const auto t = T.download(ctx.queue()), jw = JW.download(ctx.queue());
  for (size_t b = 0; b < poses; ++b) {
    SkeletonPose pose = SkeletonPose::rest(J);
    for (size_t j = 0; j < J; ++j)
      pose.rotation[j] =
          rodrigues(Eigen::Vector3d(aa[(b * J + j) * 3], aa[(b * J + j) * 3 + 1], aa[(b * J + j) * 3 + 2]));
    const auto fk = forward_kinematics(m, local_matrices(m, pose));
    const auto skin = skinning_transforms(m, fk);
    const Eigen::Matrix4d W = from_affine12(&world[12 * b]);
    for (size_t j = 0; j < J; ++j) {
      const Eigen::Matrix4d want_t = W * skin[j], want_w = W * fk[j];
      const Eigen::Matrix4d got_t = from_affine12(&t[(b * J + j) * 12]),
                            got_w = from_affine12(&jw[(b * J + j) * 12]);
      EXPECT_LT((got_t - want_t).cwiseAbs().maxCoeff(), 2e-5) << "pose " << b << " joint " << j;
      EXPECT_LT((got_w - want_w).cwiseAbs().maxCoeff(), 2e-5) << "pose " << b << " joint " << j;
    }
  }
}

TEST(DeviceKinematics, RestPoseGivesIdentityTransforms) {
  auto& ctx = test::context();
  const auto m = random_rig(9, 3);
  DeviceSkeleton skel(ctx, m);
  ocl::Buffer<float> aa(ctx, DeviceSkeleton::rest_axis_angles(m), "rest aa"), none(ctx, 0, "no world"),
      T(ctx, 9 * 12, "T"), JW(ctx, 9 * 12, "JW");
  T.poison(ctx.queue());
  skel.skinning_transforms(aa, none, 1, T, JW);
  const auto t = T.download(ctx.queue());
  for (size_t j = 0; j < 9; ++j)
    EXPECT_LT((from_affine12(&t[12 * j]) - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(), 2e-5) << j;
}

TEST(DeviceKinematics, MakeHumanRestPoseIsIdentity) {
  const auto glb = test::shared_dir() / "data" / "bodies" / "makehuman-cc0.glb";
  if (!std::filesystem::exists(glb)) GTEST_SKIP() << "needs ../shared/data";
  auto& ctx = test::context();
  const auto model = load_gltf_skin(glb).body;
  const size_t J = model.joint_count();
  DeviceSkeleton skel(ctx, model);
  ocl::Buffer<float> aa(ctx, DeviceSkeleton::rest_axis_angles(model), "rest aa"), none(ctx, 0, "no world"),
      T(ctx, J * 12, "T"), JW(ctx, J * 12, "JW");
  skel.skinning_transforms(aa, none, 1, T, JW);
  const auto t = T.download(ctx.queue());
  for (size_t j = 0; j < J; ++j)
    EXPECT_LT((from_affine12(&t[12 * j]) - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(), 1e-5)
        << model.joints[j].name;
}

}  // namespace

#include "geometry/body/builtin_skeleton.hpp"
#include "geometry/deform/canonical_pose.hpp"

namespace {

TEST(CanonicalPose, RelativeTransformsAreIdentityInTheCanonicalPoseAndComposeToThePosedOnes) {
  auto& ctx = test::context();
  const auto model = builtin_smplx_skeleton().body;
  ASSERT_EQ(model.joint_count(), 55u);
  DeviceSkeleton skel(ctx, model);
  const auto canon = smplx_canonical_axis_angles();
  EXPECT_NEAR(canon[3 * 1 + 2], M_PI / 6, 1e-6);
  EXPECT_NEAR(canon[3 * 2 + 2], -M_PI / 6, 1e-6);
  EXPECT_NEAR(canon[3 * 22], 0.2, 1e-6);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-0.6f, 0.6f);
  std::vector<float> posed(55 * 3);
  for (auto& v : posed) v = u(rng);
  ocl::Buffer<float> a(ctx, canon, "canonical"), b(ctx, posed, "posed"), none(ctx, 0, "no world"),
      Tc(ctx, 55 * 12, "Tc"), Tp(ctx, 55 * 12, "Tp"), JW(ctx, 55 * 12, "JW");
  skel.skinning_transforms(a, none, 1, Tc, JW);
  skel.skinning_transforms(b, none, 1, Tp, JW);
  const auto tc = Tc.download(ctx.queue()), tp = Tp.download(ctx.queue());
  const auto self = relative_transforms(tc, tc), rel = relative_transforms(tp, tc);
  // The canonical pose really opens the legs: the hips' transforms are not the identity.
  EXPECT_GT((from_affine12(&tc[12]) - Eigen::Matrix4d::Identity()).norm(), 0.1);
  for (size_t j = 0; j < 55; ++j) {
    EXPECT_LT((from_affine12(&self[12 * j]) - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(), 1e-5) << j;
    EXPECT_LT((from_affine12(&rel[12 * j]) * from_affine12(&tc[12 * j]) - from_affine12(&tp[12 * j]))
                  .cwiseAbs()
                  .maxCoeff(),
              1e-5)
        << j;
  }
  // Another rig: its rest pose with a named joint opened; an unknown name is an error.
  const auto m = canonical_axis_angles(model, {{"left_hip", Eigen::Vector3d(0, 0, 0.4)}});
  EXPECT_FLOAT_EQ(m[3 * 1 + 2], 0.4f);
  EXPECT_THROW(canonical_axis_angles(model, {{"no_such_joint", Eigen::Vector3d::Zero()}}),
               std::invalid_argument);
}

}  // namespace
