#include <gtest/gtest.h>

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <fstream>
#include <map>

#include <nlohmann/json.hpp>

#include "geometry/body/gltf_skin.hpp"
#include "geometry/body/kinematics.hpp"
#include "tests/support/fixtures.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

const char* kMakeHuman = "bodies/makehuman-cc0.glb";
const char* kCesiumMan = "assets/CesiumMan.glb";

Vertices rest_skinned(const BodyModel& b) {
  const Matrices4 world = forward_kinematics(b, local_matrices(b, SkeletonPose{}));
  return linear_blend_skinning(b, b.template_vertices, skinning_transforms(b, world));
}

Eigen::Matrix4d to_eigen(const aiMatrix4x4& a) {
  Eigen::Matrix4d m;
  m << a.a1, a.a2, a.a3, a.a4, a.b1, a.b2, a.b3, a.b4, a.c1, a.c2, a.c3, a.c4, a.d1, a.d2, a.d3, a.d4;
  return m;
}

}  // namespace

TEST(GltfSkin, MakeHumanBody) {
  REQUIRE_SHARED(kMakeHuman);
  const GltfSkinnedModel g = load_gltf_skin(test::shared_data(kMakeHuman));
  const BodyModel& b = g.body;
  EXPECT_EQ(b.vertex_count(), 13380u);
  EXPECT_EQ(b.triangles.rows(), 26756);
  ASSERT_EQ(b.joint_count(), 53u);
  EXPECT_EQ(b.joints[0].name, "Root");
  EXPECT_EQ(b.joints[0].parent, -1);
  EXPECT_EQ(b.up, UpAxis::Y);
  EXPECT_EQ(g.skin_names.size(), 1u);
  ASSERT_EQ(b.shape.count(), 6u);
  EXPECT_EQ(b.shape.names, (std::vector<std::string>{"male", "female", "muscle_max", "weight_max",
                                                     "height_max", "mouth_open"}));
  EXPECT_EQ(g.morph_weights, std::vector<double>(6, 0.0));
  EXPECT_LE(b.weights.max_influences(), 4u);
  // Weights sum to 1 (renormalised; the file is within 1.2e-7) and Root carries none.
  for (size_t v = 0; v < b.vertex_count(); ++v) {
    double s = 0;
    for (uint32_t k = b.weights.offsets[v]; k < b.weights.offsets[v + 1]; ++k) {
      s += b.weights.weights[k];
      EXPECT_NE(b.weights.joints[k], 0);
    }
    ASSERT_NEAR(s, 1.0, 1e-12) << v;
  }
  // Height and extent as documented: 1.666 m tall, feet on y = 0.
  EXPECT_NEAR(b.template_vertices.col(1).maxCoeff(), 1.666, 1e-3);
  EXPECT_NEAR(b.template_vertices.col(1).minCoeff(), 0.0, 2e-3);
  // Identity rest rotations; rest skinning reproduces POSITION.
  for (const auto& j : b.joints)
    EXPECT_TRUE(j.rest.rotation.isApprox(Eigen::Quaterniond::Identity(), 1e-9)) << j.name;
  EXPECT_LT((rest_skinned(b) - b.template_vertices).cwiseAbs().maxCoeff(), 1e-6);

  // Joint heads agree with joints.json, and the parents too.
  std::ifstream jf(test::shared_data("bodies/makehuman-cc0.joints.json"));
  const auto doc = nlohmann::json::parse(jf);
  const Matrices4 world = forward_kinematics(b, local_matrices(b, SkeletonPose{}));
  for (const auto& jj : doc["joints"]) {
    const size_t i = jj["index"].get<size_t>();
    ASSERT_LT(i, b.joint_count());
    EXPECT_EQ(b.joints[i].name, jj["name"].get<std::string>());
    EXPECT_EQ(b.joints[i].parent, jj["parent"].get<int>());
    const Eigen::Vector3d head(jj["head"][0].get<double>(), jj["head"][1].get<double>(),
                               jj["head"][2].get<double>());
    EXPECT_LT((world[i].topRightCorner<3, 1>() - head).norm(), 1e-5) << jj["name"];
  }

  // Part labels from the weights: hands on their own side (+X is the body's left), face on top.
  size_t counts[4] = {};
  for (size_t v = 0; v < b.vertex_count(); ++v) {
    const BodyPart p = b.part_labels[v];
    ++counts[static_cast<int>(p)];
    const double x = b.template_vertices(static_cast<Eigen::Index>(v), 0),
                 y = b.template_vertices(static_cast<Eigen::Index>(v), 1);
    if (p == BodyPart::LeftHand) {
      EXPECT_GT(x, 0.3) << v;
    }
    if (p == BodyPart::RightHand) {
      EXPECT_LT(x, -0.3) << v;
    }
    if (p == BodyPart::Face) {
      EXPECT_GT(y, 1.4) << v;
    }
  }
  EXPECT_GT(counts[static_cast<int>(BodyPart::LeftHand)], 500u);
  EXPECT_EQ(counts[static_cast<int>(BodyPart::LeftHand)],
            counts[static_cast<int>(BodyPart::RightHand)]);  // symmetric mesh
  // hm08 spends many vertices on the head: 4,069 face (the head bone's whole skin), 6,119 body.
  EXPECT_GT(counts[static_cast<int>(BodyPart::Face)], 3000u);
  EXPECT_GT(counts[static_cast<int>(BodyPart::Body)], 5000u);

  // Morph targets as shape blend shapes: height_max at 1 makes the body about 2.39 m tall.
  Eigen::VectorXd w = Eigen::VectorXd::Zero(6);
  w[4] = 1.0;
  EXPECT_NEAR(apply_blend_shapes(b.template_vertices, b.shape, w).col(1).maxCoeff(), 2.39, 0.02);
  // Bending the left elbow moves only vertices weighted to the forearm chain.
  const int elbow = b.find_joint("lowerarm_l");
  ASSERT_GE(elbow, 0);
  SkeletonPose bend = SkeletonPose::rest(b.joint_count());
  bend.rotation[static_cast<size_t>(elbow)] =
      Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const PosedBody posed = pose_body(b, bend);
  const PosedBody rest = pose_body(b, SkeletonPose::rest(b.joint_count()));
  size_t moved = 0;
  for (Eigen::Index v = 0; v < posed.vertices.rows(); ++v)
    // 1 mm: the source weights give a few right-hand vertices a 0.0006 weight on left fingers.
    if ((posed.vertices.row(v) - rest.vertices.row(v)).norm() > 1e-3) {
      ++moved;
      EXPECT_GT(b.template_vertices(v, 0), 0.0) << v;  // all on the left side
    }
  EXPECT_GT(moved, 500u);
}

TEST(GltfSkin, CesiumManJointsMatchAssimpAtEveryKey) {
  REQUIRE_SHARED(kCesiumMan);
  const auto path = test::shared_data(kCesiumMan);
  const GltfSkinnedModel g = load_gltf_skin(path);
  const BodyModel& b = g.body;
  EXPECT_EQ(b.vertex_count(), 3273u);
  EXPECT_EQ(b.triangles.rows(), 4672);
  ASSERT_EQ(b.joint_count(), 19u);
  EXPECT_EQ(b.up, UpAxis::Z);  // the mesh is Z-up; its node turns it Y-up in the scene
  EXPECT_TRUE((b.model_to_scene.topLeftCorner<3, 3>() * Eigen::Vector3d::UnitZ())
                  .isApprox(Eigen::Vector3d::UnitY(), 1e-6));
  EXPECT_LT((rest_skinned(b) - b.template_vertices).cwiseAbs().maxCoeff(), 2e-6);
  ASSERT_EQ(g.animations.size(), 1u);
  const SkeletonAnimation& anim = g.animations[0];
  EXPECT_EQ(anim.channels.size(), 57u);
  const auto keys = anim.key_times();
  EXPECT_EQ(keys.size(), 48u);
  EXPECT_NEAR(anim.end(), 2.0, 1e-6);

  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(path.string(), aiProcess_ValidateDataStructure);
  ASSERT_NE(scene, nullptr) << importer.GetErrorString();
  ASSERT_EQ(scene->mNumAnimations, 1u);
  const aiAnimation* a = scene->mAnimations[0];
  const double ticks = a->mTicksPerSecond > 0 ? a->mTicksPerSecond : 1.0;
  std::map<std::string, const aiNodeAnim*> channel_of;
  for (unsigned c = 0; c < a->mNumChannels; ++c)
    channel_of[a->mChannels[c]->mNodeName.C_Str()] = a->mChannels[c];
  EXPECT_EQ(channel_of.size(), 19u);

  // assimp's node world matrices at time t, from its own keys (exact key times: no interpolation).
  auto key_index = [&](auto* keys_array, unsigned n, double t) {
    for (unsigned k = 0; k < n; ++k)
      if (std::abs(keys_array[k].mTime / ticks - t) < 1e-5) return static_cast<int>(k);
    return -1;
  };
  std::function<Eigen::Matrix4d(const aiNode*, double)> assimp_world = [&](const aiNode* n,
                                                                           double t) -> Eigen::Matrix4d {
    Eigen::Matrix4d local = to_eigen(n->mTransformation);
    const auto it = channel_of.find(n->mName.C_Str());
    if (it != channel_of.end()) {
      const aiNodeAnim* na = it->second;
      const int kp = key_index(na->mPositionKeys, na->mNumPositionKeys, t);
      const int kr = key_index(na->mRotationKeys, na->mNumRotationKeys, t);
      const int ks = key_index(na->mScalingKeys, na->mNumScalingKeys, t);
      EXPECT_TRUE(kp >= 0 && kr >= 0 && ks >= 0) << n->mName.C_Str() << " at " << t;
      if (kp >= 0 && kr >= 0 && ks >= 0)
        local = to_eigen(aiMatrix4x4(na->mScalingKeys[ks].mValue, na->mRotationKeys[kr].mValue,
                                     na->mPositionKeys[kp].mValue));
    }
    return n->mParent ? Eigen::Matrix4d(assimp_world(n->mParent, t) * local) : local;
  };

  double worst = 0.0;
  for (double t : keys) {
    const Matrices4 world = forward_kinematics(b, local_matrices(b, anim.sample(b, t)));
    for (size_t j = 0; j < b.joint_count(); ++j) {
      const aiNode* n = scene->mRootNode->FindNode(b.joints[j].name.c_str());
      ASSERT_NE(n, nullptr) << b.joints[j].name;
      const Eigen::Matrix4d ours = b.model_to_scene * world[j];
      worst = std::max(worst, (ours - assimp_world(n, t)).cwiseAbs().maxCoeff());
    }
  }
  RecordProperty("worst_matrix_entry_difference", std::to_string(worst));
  EXPECT_LT(worst, 1e-5) << "largest matrix-entry difference over 48 keys × 19 joints";
  // Between keys the pose interpolates (it is not stuck on a key).
  const Matrices4 w0 = forward_kinematics(b, local_matrices(b, anim.sample(b, keys[3])));
  const Matrices4 wm = forward_kinematics(b, local_matrices(b, anim.sample(b, 0.5 * (keys[3] + keys[4]))));
  const Matrices4 w1 = forward_kinematics(b, local_matrices(b, anim.sample(b, keys[4])));
  const double d01 = (w0[12].topRightCorner<3, 1>() - w1[12].topRightCorner<3, 1>()).norm();
  const double d0m = (w0[12].topRightCorner<3, 1>() - wm[12].topRightCorner<3, 1>()).norm();
  EXPECT_GT(d0m, 0.2 * d01);
  EXPECT_LT(d0m, 0.8 * d01);
}

TEST(GltfSkin, SkinChoiceByName) {
  REQUIRE_SHARED(kCesiumMan);
  GltfLoadOptions opt;
  opt.skin = "no-such-skin";
  test::expect_load_error([&] { load_gltf_skin(test::shared_data(kCesiumMan), opt); }, "CesiumMan.glb",
                          "skins", "no skin named 'no-such-skin'; the file has 'Armature'");
  test::expect_load_error([&] { load_gltf_skin(test::shared_data("poses/example_smplx_poses.json")); },
                          "example_smplx_poses.json", "", "not a readable glTF");
}
