// Rotations, forward kinematics, skinning and model validation on hand-worked cases.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "geometry/body/kinematics.hpp"
#include "geometry/body/part_labels.hpp"
#include "geometry/body/rotation.hpp"
#include "tests/support/fixtures.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

const double kPi = 3.14159265358979323846;

// root (0) at the origin → elbow (1) one unit along +X → hand (2) one more unit; two vertices.
BodyModel arm() {
  BodyModel b;
  b.source = "arm";
  b.joints.resize(3);
  b.joints[0].name = "root";
  b.joints[1].name = "elbow";
  b.joints[1].parent = 0;
  b.joints[1].rest.translation = Eigen::Vector3d(1, 0, 0);
  b.joints[2].name = "hand";
  b.joints[2].parent = 1;
  b.joints[2].rest.translation = Eigen::Vector3d(1, 0, 0);
  b.joints[1].inverse_bind(0, 3) = -1;
  b.joints[2].inverse_bind(0, 3) = -2;
  b.template_vertices.resize(3, 3);
  b.template_vertices << 1.5, 0, 0, 2.5, 0, 0, 1, 0.1, 0;
  b.triangles.resize(1, 3);
  b.triangles << 0, 1, 2;
  Eigen::MatrixXd w(3, 3);
  w << 0, 1, 0, 0, 0, 1, 0.5, 0.5, 0;
  b.weights = SkinningWeights::from_dense(w);
  return b;
}

}  // namespace

TEST(Rotation, RodriguesHandWorked) {
  EXPECT_TRUE(rodrigues(Eigen::Vector3d::Zero()).isIdentity(0.0));
  const Eigen::Matrix3d rz = rodrigues(Eigen::Vector3d(0, 0, kPi / 2));
  EXPECT_LT((rz * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY()).norm(), 1e-15);
  EXPECT_LT((rz * Eigen::Vector3d::UnitY() + Eigen::Vector3d::UnitX()).norm(), 1e-15);
  // Half turn about (1,1,0)/√2 swaps x and y and flips z.
  const Eigen::Matrix3d half = rodrigues(Eigen::Vector3d(1, 1, 0).normalized() * kPi);
  Eigen::Matrix3d want;
  want << 0, 1, 0, 1, 0, 0, 0, 0, -1;
  EXPECT_LT((half - want).cwiseAbs().maxCoeff(), 1e-15);
  // Tiny angles stay accurate (the Taylor branch) and agree with the exact branch at its edge.
  for (double a : {1e-9, 1e-7, 9e-7, 1.1e-6, 1e-3, 1.0, 3.0}) {
    const Eigen::Vector3d r = Eigen::Vector3d(0.3, -0.5, 0.8).normalized() * a;
    const Eigen::Matrix3d ref = Eigen::AngleAxisd(a, r.normalized()).toRotationMatrix();
    EXPECT_LT((rodrigues(r) - ref).cwiseAbs().maxCoeff(), 1e-15) << a;
    EXPECT_LT((axis_angle_from_matrix(rodrigues(r)) - r).norm(), a > 1e-6 ? 1e-12 : 1e-9) << a;
  }
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0, 2);
  for (int i = 0; i < 100; ++i) {
    const Eigen::Matrix3d r = rodrigues(Eigen::Vector3d(n(rng), n(rng), n(rng)));
    EXPECT_TRUE((r.transpose() * r).isIdentity(1e-14));
    EXPECT_NEAR(r.determinant(), 1.0, 1e-14);
  }
}

TEST(Rotation, UpAxisChange) {
  const Eigen::Matrix3d z2y = up_axis_change(UpAxis::Z, UpAxis::Y);
  EXPECT_EQ(z2y * Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitY());
  EXPECT_EQ(z2y * Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitX());
  EXPECT_EQ(z2y * Eigen::Vector3d::UnitY(), -Eigen::Vector3d::UnitZ());
  EXPECT_TRUE((up_axis_change(UpAxis::Y, UpAxis::Z) * z2y).isIdentity(0.0));
  EXPECT_EQ(z2y.determinant(), 1.0);
  EXPECT_TRUE(up_axis_change(UpAxis::Y, UpAxis::Y).isIdentity(0.0));
}

TEST(Kinematics, ForwardKinematicsHandWorked) {
  const BodyModel b = arm();
  ASSERT_NO_THROW(b.validate());
  SkeletonPose pose = SkeletonPose::rest(3);
  pose.rotation[0] = rodrigues(Eigen::Vector3d(0, 0, kPi / 2));  // arm now points along +Y
  pose.rotation[1] = rodrigues(Eigen::Vector3d(0, 0, kPi / 2));  // forearm bends back to −X
  const Matrices4 w = forward_kinematics(b, local_matrices(b, pose));
  EXPECT_LT((w[1].topRightCorner<3, 1>() - Eigen::Vector3d(0, 1, 0)).norm(), 1e-15);
  EXPECT_LT((w[2].topRightCorner<3, 1>() - Eigen::Vector3d(-1, 1, 0)).norm(), 1e-15);
  const PosedBody p = pose_body(b, pose);
  EXPECT_LT((p.vertices.row(0) - Eigen::RowVector3d(-0.5, 1, 0)).norm(), 1e-15);  // on the forearm
  EXPECT_LT((p.vertices.row(1) - Eigen::RowVector3d(-1.5, 1, 0)).norm(), 1e-15);  // on the hand
  // Half root, half elbow: the average of the two rigid images of (1, 0.1, 0).
  // (The elbow frame has turned 180°: its offset (0, 0.1, 0) now points down from (0, 1, 0).)
  const Eigen::Vector3d by_root(-0.1, 1, 0), by_elbow(0, 0.9, 0);
  EXPECT_LT((p.vertices.row(2).transpose() - 0.5 * (by_root + by_elbow)).norm(), 1e-15);
  // Scale and translation overrides: a root scaled ×2 doubles the whole chain.
  pose = SkeletonPose::rest(3);
  pose.scale[0] = Eigen::Vector3d(2, 2, 2);
  pose.translation[0] = Eigen::Vector3d(0, 0, 5);
  const PosedBody s = pose_body(b, pose);
  EXPECT_LT((s.vertices.row(1) - Eigen::RowVector3d(5, 0, 5)).norm(), 1e-15);
  // pose.world moves everything, joints included.
  pose = SkeletonPose::rest(3);
  pose.world.topRightCorner<3, 1>() = Eigen::Vector3d(0, 0, 1);
  const PosedBody moved = pose_body(b, pose);
  EXPECT_LT((moved.vertices.row(1) - Eigen::RowVector3d(2.5, 0, 1)).norm(), 1e-15);
  EXPECT_LT((moved.joint_world[2].topRightCorner<3, 1>() - Eigen::Vector3d(2, 0, 1)).norm(), 1e-15);
}

TEST(Kinematics, JointOrderNeedNotBeParentsFirst) {
  BodyModel b = arm();
  // Reverse the joints: hand (0) → elbow (1) → root (2).
  std::swap(b.joints[0], b.joints[2]);
  b.joints[0].parent = 1;
  b.joints[1].parent = 2;
  b.joints[2].parent = -1;
  Eigen::MatrixXd w(3, 3);
  w << 0, 1, 0, 1, 0, 0, 0, 0.5, 0.5;
  b.weights = SkinningWeights::from_dense(w);
  EXPECT_EQ(parents_first_order(b), (std::vector<int>{2, 1, 0}));
  SkeletonPose pose = SkeletonPose::rest(3);
  pose.rotation[2] = rodrigues(Eigen::Vector3d(0, 0, kPi / 2));
  pose.rotation[1] = rodrigues(Eigen::Vector3d(0, 0, kPi / 2));
  const PosedBody p = pose_body(b, pose);
  EXPECT_LT((p.vertices.row(1) - Eigen::RowVector3d(-1.5, 1, 0)).norm(), 1e-15);
  b.joints[2].parent = 0;  // hand → elbow → root → hand
  test::expect_load_error([&] { parents_first_order(b); }, "arm", "joint 0 (hand)",
                          "cycle");  // validate and the order name the same joint
  test::expect_load_error([&] { b.validate(); }, "arm", "joint 0 (hand)", "cycle");
}

TEST(Kinematics, ValidateNamesTheBrokenPart) {
  {
    BodyModel b = arm();
    b.weights.weights[2] = 0.7;  // vertex 2: 0.7 + 0.5
    test::expect_load_error([&] { b.validate(); }, "arm", "weights", "weights of vertex 2 sum to 1.2");
  }
  {
    BodyModel b = arm();
    b.weights.joints[0] = 7;
    test::expect_load_error([&] { b.validate(); }, "arm", "weights",
                            "vertex 0 is bound to joint 7, out of range [0, 3)");
  }
  {
    BodyModel b = arm();
    b.joints[2].parent = 3;
    test::expect_load_error([&] { b.validate(); }, "arm", "joint 2 (hand)", "parent index 3 out of range");
  }
  {
    BodyModel b = arm();
    b.triangles(0, 1) = 3;
    test::expect_load_error([&] { b.validate(); }, "arm", "triangles", "triangle 0 uses vertex 3");
  }
  {
    BodyModel b = arm();
    b.template_vertices(1, 2) = std::nan("");
    test::expect_load_error([&] { b.validate(); }, "arm", "vertices", "NaN");
  }
  {
    BodyModel b = arm();
    b.shape.directions = Eigen::MatrixXd::Zero(8, 1);
    test::expect_load_error([&] { b.validate(); }, "arm", "shape blend shapes",
                            "8 rows, expected 3 × 3 vertices");
  }
  {
    BodyModel b = arm();
    b.pose_correctives.directions = Eigen::MatrixXd::Zero(9, 17);
    test::expect_load_error([&] { b.validate(); }, "arm", "pose correctives",
                            "17 columns, expected 9 × (joints − 1) = 18");
  }
}

TEST(Kinematics, SparseDenseWeightsAndBlendShapes) {
  Eigen::MatrixXd dense(2, 4);
  dense << 0.25, 0, 0.75, 0, 0.1, 0.2, 0.3, 0.4;
  const SkinningWeights w = SkinningWeights::from_dense(dense);
  EXPECT_EQ(w.offsets, (std::vector<uint32_t>{0, 2, 6}));
  EXPECT_EQ(w.max_influences(), 4u);
  EXPECT_EQ(w.to_dense(4), dense);
  EXPECT_EQ(SkinningWeights::from_dense(dense, 0.15).max_influences(), 3u);
  SkinningWeights n = w;
  n.weights[0] = 0.5;  // sums to 1.25
  normalise_weights(n);
  EXPECT_DOUBLE_EQ(n.weights[0], 0.4);
  EXPECT_DOUBLE_EQ(n.weights[1], 0.6);

  Vertices rest(2, 3);
  rest << 0, 0, 0, 1, 1, 1;
  BlendShapes s;
  s.directions = Eigen::MatrixXd::Zero(6, 2);
  s.directions(0, 0) = 1;  // vertex 0, x
  s.directions(5, 1) = 2;  // vertex 1, z
  Eigen::VectorXd c(2);
  c << 0.5, -1;
  const Vertices out = apply_blend_shapes(rest, s, c);
  EXPECT_EQ(out(0, 0), 0.5);
  EXPECT_EQ(out(1, 2), -1.0);
  EXPECT_EQ(apply_blend_shapes(rest, s, Eigen::VectorXd::Ones(1))(0, 0),
            1.0);  // fewer coefficients: rest zero
  EXPECT_THROW(apply_blend_shapes(rest, s, Eigen::VectorXd::Ones(3)), std::invalid_argument);
}

TEST(PartLabels, FromJointNamesAndWeights) {
  BodyModel b;
  const char* names[] = {"pelvis",     "spine",       "head",        "jaw",
                         "left_wrist", "left_index1", "right_wrist", "hand_r_child"};
  const int parents[] = {-1, 0, 1, 2, 1, 4, 1, 6};
  for (int j = 0; j < 8; ++j) {
    Joint jt;
    jt.name = names[j];
    jt.parent = parents[j];
    b.joints.push_back(jt);
  }
  EXPECT_EQ(joint_parts(b), (std::vector<BodyPart>{BodyPart::Body, BodyPart::Body, BodyPart::Face,
                                                   BodyPart::Face, BodyPart::LeftHand, BodyPart::LeftHand,
                                                   BodyPart::RightHand, BodyPart::RightHand}));
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(4, 8);
  w(0, 3) = 0.6, w(0, 1) = 0.4;                 // mostly jaw: face
  w(1, 5) = 0.3, w(1, 4) = 0.3, w(1, 1) = 0.4;  // 0.6 on the left hand
  w(2, 7) = 1.0;
  w(3, 0) = 0.5, w(3, 2) = 0.5;  // a tie goes to the first part, body
  b.weights = SkinningWeights::from_dense(w);
  EXPECT_EQ(part_labels_from_weights(b),
            (std::vector<BodyPart>{BodyPart::Face, BodyPart::LeftHand, BodyPart::RightHand, BodyPart::Body}));
  // Unreal/Mixamo names.
  b.joints[4].name = "mixamorig:LeftHand";
  b.joints[6].name = "hand_r";
  b.joints[2].name = "Head";
  auto parts = joint_parts(b);
  EXPECT_EQ(parts[4], BodyPart::LeftHand);
  EXPECT_EQ(parts[6], BodyPart::RightHand);
  EXPECT_EQ(parts[2], BodyPart::Face);
  // 3ds Max and Blender names; a forehead is not a head, a hand's end site stays in the hand.
  b.joints[4].name = "Bip01 L Hand";
  b.joints[6].name = "hand.R";
  b.joints[2].name = "forehead";
  b.joints[1].name =
      "Bip01 Head";  // spine renamed: its subtree (head, jaw, both hands' parents) becomes face
  parts = joint_parts(b);
  EXPECT_EQ(parts[4], BodyPart::LeftHand);
  EXPECT_EQ(parts[6], BodyPart::RightHand);
  EXPECT_EQ(parts[2], BodyPart::Face);  // under "Bip01 Head" now
  EXPECT_EQ(parts[0], BodyPart::Body);
  EXPECT_EQ(parts[7], BodyPart::RightHand);  // the nearest part root wins
}
