// The glTF loader on generated fixtures (make_gltf_fixtures.py) whose expected skinned vertices
// and joint matrices numpy computed from the glTF 2.0 specification.
#include <gtest/gtest.h>

#include <fstream>

#include <nlohmann/json.hpp>

#include "geometry/body/gltf_skin.hpp"
#include "geometry/body/kinematics.hpp"
#include "tests/support/fixtures.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

nlohmann::json expected() {
  std::ifstream f(test::geometry_fixture("skinned.expected.json"));
  return nlohmann::json::parse(f);
}

Eigen::MatrixXd matrix(const nlohmann::json& rows) {
  Eigen::MatrixXd m(static_cast<Eigen::Index>(rows.size()), static_cast<Eigen::Index>(rows[0].size()));
  for (size_t r = 0; r < rows.size(); ++r)
    for (size_t c = 0; c < rows[r].size(); ++c)
      m(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) = rows[r][c].get<double>();
  return m;
}

}  // namespace

TEST(GltfFixture, TextAndBinaryLoadTheSameModel) {
  REQUIRE_GEOMETRY_FIXTURES();
  const auto want = expected();
  for (const char* f : {"skinned.gltf", "skinned.glb"}) {
    SCOPED_TRACE(f);
    const GltfSkinnedModel g = load_gltf_skin(test::geometry_fixture(f));
    const BodyModel& b = g.body;
    EXPECT_EQ(g.skin_names, (std::vector<std::string>{"body", "alt"}));
    EXPECT_EQ(b.name, "body");
    ASSERT_EQ(b.vertex_count(), want["vertex_count"].get<size_t>());
    EXPECT_EQ(static_cast<size_t>(b.triangles.rows()), want["triangle_count"].get<size_t>());
    ASSERT_EQ(b.joint_count(), 7u);
    for (size_t j = 0; j < 7; ++j) {
      EXPECT_EQ(b.joints[j].name, want["skin0_joint_names"][j].get<std::string>());
      EXPECT_EQ(b.joints[j].parent, want["skin0_parents"][j].get<int>());
    }
    EXPECT_TRUE(b.model_to_scene.isApprox(matrix(want["mesh_world"]), 1e-12));
    // Z_UP above the mesh: the model is Z-up.
    EXPECT_EQ(b.up, UpAxis::Z);
    // Up to 8 slots, duplicates merged, normalised bytes/shorts decoded, then renormalised.
    EXPECT_EQ(b.weights.max_influences(), 6u);
    EXPECT_LT((b.weights.to_dense(7) - matrix(want["dense_weights"])).cwiseAbs().maxCoeff(), 1e-12);
    ASSERT_EQ(b.shape.count(), 2u);
    EXPECT_EQ(b.shape.names, (std::vector<std::string>{"smile", "tall"}));
    EXPECT_EQ(g.morph_weights, (std::vector<double>{0.25, 0.0}));
    // Hands found by name: left_wrist and its child left_finger.
    EXPECT_EQ(b.part_labels.size(), b.vertex_count());

    // Rest skinning reproduces POSITION (IBMs are inverse(joint world) · mesh world).
    const Matrices4 rest_world = forward_kinematics(b, local_matrices(b, SkeletonPose{}));
    const Vertices rest = linear_blend_skinning(b, b.template_vertices, skinning_transforms(b, rest_world));
    EXPECT_LT((rest - b.template_vertices).cwiseAbs().maxCoeff(), 1e-6);

    // Morphs (dense and sparse) and a pose that replaces rotations (of a matrix-given joint too).
    const Eigen::VectorXd morph =
        Eigen::Map<const Eigen::VectorXd>(want["morph_coefficients"].get<std::vector<double>>().data(), 2);
    const BodyModel morphed = shaped_model(b, morph);
    EXPECT_LT((morphed.template_vertices - matrix(want["morphed_rest"])).cwiseAbs().maxCoeff(), 1e-7);
    SkeletonPose pose = SkeletonPose::rest(7);
    for (const auto& [name, q] : want["pose_rotations_xyzw"].items()) {
      const int j = b.find_joint(name);
      ASSERT_GE(j, 0) << name;
      pose.rotation[static_cast<size_t>(j)] =
          Eigen::Quaterniond(q[3].get<double>(), q[0].get<double>(), q[1].get<double>(), q[2].get<double>())
              .toRotationMatrix();
    }
    const auto& th = want["pose_hips_translation"];
    pose.translation[static_cast<size_t>(b.find_joint("hips"))] =
        Eigen::Vector3d(th[0].get<double>(), th[1].get<double>(), th[2].get<double>());
    const PosedBody posed = pose_body(morphed, pose);
    EXPECT_LT((posed.vertices - matrix(want["posed_vertices"])).cwiseAbs().maxCoeff(), 1e-6);

    // Animation: morph-weight and non-joint channels skipped; LINEAR, STEP, CUBICSPLINE sampled.
    ASSERT_EQ(g.animations.size(), 1u);
    const SkeletonAnimation& anim = g.animations[0];
    EXPECT_EQ(anim.name, "wave");
    EXPECT_EQ(anim.channels.size(), 4u);
    EXPECT_EQ(anim.key_times().size(), 3u);
    EXPECT_DOUBLE_EQ(anim.end(), 1.25);
    for (const auto& s : want["animation_samples"]) {
      const double t = s["time"].get<double>();
      SCOPED_TRACE("t = " + std::to_string(t));
      const Matrices4 world = forward_kinematics(b, local_matrices(b, anim.sample(b, t)));
      for (size_t j = 0; j < 7; ++j) {
        const Eigen::MatrixXd w = matrix(s["joint_world_in_model"][b.joints[j].name]);
        EXPECT_LT((world[j] - w).cwiseAbs().maxCoeff(), 1e-6) << b.joints[j].name;
      }
    }
  }
}

TEST(GltfFixture, SecondSkinByName) {
  REQUIRE_GEOMETRY_FIXTURES();
  GltfLoadOptions opt;
  opt.skin = "alt";
  const GltfSkinnedModel g = load_gltf_skin(test::geometry_fixture("skinned.gltf"), opt);
  EXPECT_EQ(g.body.name, "alt");
  EXPECT_EQ(g.body.joint_count(), 3u);
  EXPECT_EQ(g.body.vertex_count(), 3u);
  EXPECT_EQ(g.body.shape.count(), 0u);
  EXPECT_EQ(g.body.up, UpAxis::Z);  // its mesh node sits under Z_UP as well
  opt.skin = "nope";
  test::expect_load_error([&] { load_gltf_skin(test::geometry_fixture("skinned.gltf"), opt); },
                          "skinned.gltf", "skins", "no skin named 'nope'; the file has 'body', 'alt'");
}

TEST(GltfFixture, BrokenFilesNameFileAndField) {
  REQUIRE_GEOMETRY_FIXTURES();
  auto load = [](const char* f) { return [f] { load_gltf_skin(test::geometry_fixture(f)); }; };
  const std::string a = "meshes[0].primitives[0]", b = "meshes[0].primitives[1]";
  test::expect_load_error(load("broken_joint_out_of_range.gltf"), "broken_joint_out_of_range",
                          a + ".JOINTS_0", "vertex 3 uses joint 9, the skin has 7 joints");
  test::expect_load_error(load("broken_weights_sum.gltf"), "broken_weights_sum", a + ".WEIGHTS_0",
                          "weights of vertex 4 sum to");
  test::expect_load_error(load("broken_nan_position.gltf"), "broken_nan_position", b + ".POSITION",
                          "element 2 is not finite");
  test::expect_load_error(load("broken_missing_position.gltf"), "broken_missing_position", b + ".POSITION",
                          "missing attribute");
  test::expect_load_error(load("broken_strip_mode.gltf"), "broken_strip_mode", a, "mode 5 is not TRIANGLES");
  test::expect_load_error(load("broken_ibm_count.gltf"), "broken_ibm_count", "inverseBindMatrices",
                          "5 matrices for 7 joints");
  test::expect_load_error(load("broken_unpaired_joints.gltf"), "broken_unpaired_joints", a + ".WEIGHTS_1",
                          "missing attribute");
  test::expect_load_error(load("broken_unnormalized_weights.gltf"), "broken_unnormalized_weights",
                          a + ".WEIGHTS_0", "must be normalized");
  test::expect_load_error(load("broken_accessor_past_end.gltf"), "broken_accessor_past_end", b + ".POSITION",
                          "runs past the end");
  test::expect_load_error(load("broken_bad_rotation.gltf"), "broken_bad_rotation", "nodes[6] (head)",
                          "zero length");
  test::expect_load_error(load("broken_truncated.glb"), "broken_truncated.glb", "", "not a readable glTF");
  test::expect_load_error(load("no_such.glb"), "no_such.glb", "", "cannot open file");
}
