#include <gtest/gtest.h>

#include "geometry/body/kinematics.hpp"
#include "geometry/io/npy.hpp"
#include "geometry/body/rotation.hpp"
#include "geometry/body/smplx_model.hpp"
#include "geometry/body/smplx_pose.hpp"
#include "tests/support/fixtures.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

const std::vector<int> kSmplxParents = {-1, 0,  0,  0,  1,  2,  3,  4,  5,  6,  7,  8,  9,  9,
                                        9,  12, 13, 14, 16, 17, 18, 19, 15, 15, 15, 20, 25, 26,
                                        20, 28, 29, 20, 31, 32, 20, 34, 35, 20, 37, 38, 21, 40,
                                        41, 21, 43, 44, 21, 46, 47, 21, 49, 50, 21, 52, 53};

Eigen::MatrixXd read_matrix(const std::string& name) {
  const NpyArray a = read_npy(test::geometry_fixture(name));
  const size_t cols = a.ndim() == 1 ? 1 : a.shape[1];
  Eigen::MatrixXd m(static_cast<Eigen::Index>(a.shape[0]), static_cast<Eigen::Index>(cols));
  const auto d = a.to_doubles();
  for (size_t i = 0; i < d.size(); ++i)
    m(static_cast<Eigen::Index>(i / cols), static_cast<Eigen::Index>(i % cols)) = d[i];
  return m;
}

// The fixture's pose as a SmplxPose: 55 axis-angle rows, full hands, no hand mean.
SmplxPose fixture_pose() {
  const Eigen::MatrixXd p = read_matrix("pose.npy");
  std::vector<double> full(165);
  for (int j = 0; j < 55; ++j)
    for (int c = 0; c < 3; ++c) full[static_cast<size_t>(3 * j + c)] = p(j, c);
  SmplxPose pose = SmplxPose::from_full_pose(full.data());
  pose.transl = read_matrix("transl.npy").col(0);
  pose.betas = read_matrix("betas.npy").col(0);
  pose.expression = read_matrix("expression.npy").col(0);
  return pose;
}

const std::vector<std::string> kGoodFixtures = {"smplx_f32_c_deflated", "smplx_f64_fortran_stored",
                                                "smplx_be_f8_stored", "smplx_be_f4_fortran_deflated",
                                                "smplx_old20_f64"};

}  // namespace

TEST(SmplxModel, JointNamesAndHierarchy) {
  const auto& names = smplx_joint_names();
  ASSERT_EQ(names.size(), 55u);
  EXPECT_EQ(names[0], "pelvis");
  EXPECT_EQ(names[15], "head");
  EXPECT_EQ(names[21], "right_wrist");
  EXPECT_EQ(names[24], "right_eye");
  EXPECT_EQ(names[25], "left_index1");
  EXPECT_EQ(names[39], "left_thumb3");
  EXPECT_EQ(names[54], "right_thumb3");
}

TEST(SmplxModel, LoadsEveryLayoutAndMatchesNumpy) {
  REQUIRE_GEOMETRY_FIXTURES();
  const SmplxPose pose = fixture_pose();
  for (const auto& name : kGoodFixtures) {
    SCOPED_TRACE(name);
    const SmplxModel m = load_smplx(test::geometry_fixture(name + ".npz"));
    const BodyModel& b = m.body;
    ASSERT_EQ(b.joint_count(), 55u);
    ASSERT_EQ(b.vertex_count(), 110u);
    EXPECT_EQ(b.triangles.rows(), 110);
    for (int j = 0; j < 55; ++j) {
      EXPECT_EQ(b.joints[static_cast<size_t>(j)].parent, kSmplxParents[static_cast<size_t>(j)]) << j;
      EXPECT_EQ(b.joints[static_cast<size_t>(j)].name, smplx_joint_names()[static_cast<size_t>(j)]);
      EXPECT_TRUE(b.joints[static_cast<size_t>(j)].rest.rotation.isApprox(Eigen::Quaterniond::Identity()));
    }
    EXPECT_EQ(b.shape.count(), 10u);
    EXPECT_EQ(b.expression.count(), 10u);
    EXPECT_EQ(b.pose_correctives.count(), 9u * 54u);
    EXPECT_EQ(b.up, UpAxis::Y);
    EXPECT_FALSE(m.left_hand.empty());
    EXPECT_EQ(m.right_hand.components.rows(), 45);
    EXPECT_EQ(b.part_labels.size(), 110u);
    EXPECT_LE(b.weights.max_influences(), 3u);

    // Closed form from numpy: shaped template and regressed joints.
    const BodyModel shaped = shaped_model(b, pose.betas, pose.expression);
    const Eigen::MatrixXd want_shaped = read_matrix(name + ".expected_shaped.npy");
    EXPECT_LT((shaped.template_vertices - want_shaped).cwiseAbs().maxCoeff(), 1e-12);
    const Eigen::MatrixXd want_joints = read_matrix(name + ".expected_joints.npy");
    EXPECT_LT((rest_joint_positions(shaped) - want_joints).cwiseAbs().maxCoeff(), 1e-12);
    // The rest world matrices put every joint at its regressed position, so T_j = I at rest.
    const Matrices4 rest_world = forward_kinematics(shaped, local_matrices(shaped, SkeletonPose{}));
    for (size_t j = 0; j < 55; ++j) {
      EXPECT_LT(
          (rest_world[j].topRightCorner<3, 1>() - want_joints.row(static_cast<Eigen::Index>(j)).transpose())
              .norm(),
          1e-12);
      EXPECT_TRUE((rest_world[j] * shaped.joints[j].inverse_bind).isIdentity(1e-12));
    }

    // And posed: pose correctives, FK, LBS and transl.
    SmplxPoseOptions flat;
    flat.flat_hand_mean = true;
    const PosedBody posed = pose_smplx(m, pose, flat);
    EXPECT_LT((posed.vertices - read_matrix(name + ".expected_posed_vertices.npy")).cwiseAbs().maxCoeff(),
              1e-11);
    const Eigen::MatrixXd want_posed_joints = read_matrix(name + ".expected_posed_joints.npy");
    for (size_t j = 0; j < 55; ++j)
      EXPECT_LT((posed.joint_world[j].topRightCorner<3, 1>() -
                 want_posed_joints.row(static_cast<Eigen::Index>(j)).transpose())
                    .norm(),
                1e-12);
  }
}

TEST(SmplxModel, LayoutsAgreeWithEachOther) {
  REQUIRE_GEOMETRY_FIXTURES();
  // Same float64 numbers, different storage: Fortran-stored and big-endian C must load identically.
  const SmplxModel a = load_smplx(test::geometry_fixture("smplx_f64_fortran_stored.npz"));
  const SmplxModel b = load_smplx(test::geometry_fixture("smplx_be_f8_stored.npz"));
  EXPECT_EQ(a.body.template_vertices, b.body.template_vertices);
  EXPECT_EQ(a.body.shape.directions, b.body.shape.directions);
  EXPECT_EQ(a.body.expression.directions, b.body.expression.directions);
  EXPECT_EQ(a.body.pose_correctives.directions, b.body.pose_correctives.directions);
  EXPECT_EQ(a.body.triangles, b.body.triangles);
  EXPECT_EQ(a.body.weights.weights, b.body.weights.weights);
  EXPECT_EQ(a.left_hand.components, b.left_hand.components);
}

TEST(SmplxModel, RestPoseIsTheTemplateAndCountsAreOptions) {
  REQUIRE_GEOMETRY_FIXTURES();
  SmplxLoadOptions opt;
  opt.shape_count = 4;
  opt.expression_count = 3;
  const SmplxModel m = load_smplx(test::geometry_fixture("smplx_f32_c_deflated.npz"), opt);
  EXPECT_EQ(m.body.shape.count(), 4u);
  EXPECT_EQ(m.body.expression.count(), 3u);
  SmplxPoseOptions flat;
  flat.flat_hand_mean = true;
  const PosedBody rest = pose_smplx(m, SmplxPose{}, flat);
  EXPECT_LT((rest.vertices - m.body.template_vertices).cwiseAbs().maxCoeff(), 1e-14);
  // Without flat_hand_mean the hand mean bends the fingers; without pose correctives (which
  // spread any rotation over the whole mesh) only hand-skinned vertices move.
  SmplxModel rigid = m;
  rigid.body.pose_correctives = BlendShapes{};
  const PosedBody meaned = pose_smplx(rigid, SmplxPose{}, SmplxPoseOptions{});
  EXPECT_GT((meaned.vertices - m.body.template_vertices).cwiseAbs().maxCoeff(), 1e-3);
  const Eigen::MatrixXd dense = m.body.weights.to_dense(55);
  for (Eigen::Index v = 0; v < dense.rows(); ++v)
    if (dense.row(v).segment(25, 30).sum() == 0.0) {
      EXPECT_LT((meaned.vertices.row(v) - m.body.template_vertices.row(v)).norm(), 1e-14) << v;
    }
}

TEST(SmplxModel, HandPcaAndFlatHandMean) {
  REQUIRE_GEOMETRY_FIXTURES();
  const SmplxModel m = load_smplx(test::geometry_fixture("smplx_f64_fortran_stored.npz"));
  SmplxPose pca;
  pca.hands_pca = true;
  pca.left_hand = Eigen::VectorXd::LinSpaced(6, -0.5, 0.7);
  pca.right_hand = Eigen::VectorXd::LinSpaced(12, 0.3, -0.4);
  // The same pose written out as axis-angle: components' first rows times the coefficients + mean.
  SmplxPose full;
  full.left_hand = m.left_hand.components.topRows(6).transpose() * pca.left_hand + m.left_hand.mean;
  full.right_hand = m.right_hand.components.topRows(12).transpose() * pca.right_hand + m.right_hand.mean;
  SmplxPoseOptions flat;
  flat.flat_hand_mean = true;
  const auto r_pca = smplx_joint_rotations(m, pca);
  const auto r_full = smplx_joint_rotations(m, full, flat);
  EXPECT_LT((r_pca - r_full).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_LT((pose_smplx(m, pca).vertices - pose_smplx(m, full, flat).vertices).cwiseAbs().maxCoeff(), 1e-12);
  // Row 25 is left_index1: the first three of the 45 hand values.
  EXPECT_LT((r_pca.row(25).transpose() - full.left_hand.head<3>()).norm(), 1e-14);
  EXPECT_LT((r_pca.row(54).transpose() - full.right_hand.tail<3>()).norm(), 1e-14);
  pca.left_hand = Eigen::VectorXd::Ones(46);
  EXPECT_THROW(smplx_joint_rotations(m, pca), std::invalid_argument);
}

TEST(SmplxModel, ZUpCaptureFrameIsConvertedExplicitly) {
  REQUIRE_GEOMETRY_FIXTURES();
  const SmplxModel m = load_smplx(test::geometry_fixture("smplx_f64_fortran_stored.npz"));
  SmplxPose pose = fixture_pose();
  SmplxPoseOptions flat;
  flat.flat_hand_mean = true;
  const PosedBody y_up = pose_smplx(m, pose, flat);
  pose.frame.up = UpAxis::Z;
  const PosedBody from_z = pose_smplx(m, pose, flat);
  const Eigen::Matrix3d c = up_axis_change(UpAxis::Z, UpAxis::Y);
  EXPECT_LT((from_z.vertices - y_up.vertices * c.transpose()).cwiseAbs().maxCoeff(), 1e-12);
  // A body lying along +Z (captured Z-up, rotated −90° about X by global_orient) stands up in Y.
  EXPECT_TRUE((c * Eigen::Vector3d::UnitZ()).isApprox(Eigen::Vector3d::UnitY()));
  // Centimetre captures: transl is scaled, the body is not.
  SmplxPose cm;
  cm.transl = Eigen::Vector3d(0, 100, 0);
  cm.frame.metres_per_unit = 0.01;
  const PosedBody moved = pose_smplx(m, cm, flat);
  const PosedBody at_rest = pose_smplx(m, SmplxPose{}, flat);
  EXPECT_LT(
      ((moved.vertices.rowwise() - Eigen::RowVector3d(0, 1, 0)) - at_rest.vertices).cwiseAbs().maxCoeff(),
      1e-12);
}

TEST(SmplxModel, BrokenFilesNameFileAndField) {
  REQUIRE_GEOMETRY_FIXTURES();
  auto load = [](const char* f) { return [f] { load_smplx(test::geometry_fixture(f)); }; };
  test::expect_load_error(load("broken_missing_key.npz"), "broken_missing_key.npz", "J_regressor",
                          "missing key");
  test::expect_load_error(load("broken_wrong_shape.npz"), "broken_wrong_shape.npz", "posedirs",
                          "expected shape (110, 3, 486), got (110, 3, 100)");
  test::expect_load_error(load("broken_wrong_dtype.npz"), "broken_wrong_dtype.npz", "v_template",
                          "expected float32 or float64, got dtype '<i4'");
  test::expect_load_error(load("broken_nan.npz"), "broken_nan.npz", "shapedirs", "is nan");
  test::expect_load_error(load("broken_parent_out_of_range.npz"), "broken_parent_out_of_range.npz",
                          "kintree_table", "joint 30 has parent 99, out of range [0, 55)");
  test::expect_load_error(load("broken_face_out_of_range.npz"), "broken_face_out_of_range.npz", "f",
                          "face 5 uses vertex 117");
  test::expect_load_error(load("broken_weights_sum.npz"), "broken_weights_sum.npz", "weights",
                          "weights of vertex 17 sum to 1.5");
  test::expect_load_error(load("broken_pickled_weights.npz"), "broken_pickled_weights.npz", "weights",
                          "pickled Python objects");
  test::expect_load_error(load("broken_truncated.npz"), "broken_truncated.npz", "", "cannot open as an .npz");
  test::expect_load_error(load("broken_short_entry.npz"), "broken_short_entry.npz", "weights",
                          "truncated data");
}
