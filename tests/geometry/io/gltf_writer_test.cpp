// The skinned .glb writer: tinygltf reloads what was written bit for bit, the file is valid glTF
// as players need it (POSITION min/max, weights summing to 1, joints < J, IBM · rest world = I),
// bad inputs are refused by field, and the host player does what the glTF spec says.
#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <cmath>
#include <cstring>
#include <fstream>

#include "geometry/io/gltf_writer.hpp"
#include "tests/geometry/io/gltf_writer_fixture.hpp"
#include "tests/support/test_context.hpp"

namespace ctrlavatar::geometry {
namespace {

tinygltf::Model reload(const std::filesystem::path& p) {
  tinygltf::TinyGLTF loader;
  tinygltf::Model m;
  std::string err, warn;
  EXPECT_TRUE(loader.LoadBinaryFromFile(&m, &err, &warn, p.string())) << err;
  EXPECT_TRUE(err.empty()) << err;
  return m;
}

// The raw bytes of an accessor (tightly packed, as the writer stores them).
template <typename T>
std::vector<T> raw(const tinygltf::Model& m, int accessor) {
  const auto& a = m.accessors.at(static_cast<size_t>(accessor));
  const auto& v = m.bufferViews.at(static_cast<size_t>(a.bufferView));
  const size_t n =
      a.count * static_cast<size_t>(tinygltf::GetNumComponentsInType(static_cast<uint32_t>(a.type)));
  EXPECT_EQ(static_cast<size_t>(tinygltf::GetComponentSizeInBytes(static_cast<uint32_t>(a.componentType))),
            sizeof(T));
  EXPECT_LE(v.byteOffset + a.byteOffset + n * sizeof(T), m.buffers[0].data.size());
  std::vector<T> out(n);
  std::memcpy(out.data(), m.buffers[0].data.data() + v.byteOffset + a.byteOffset, n * sizeof(T));
  return out;
}

std::vector<float> as_float(const Eigen::Ref<const Eigen::MatrixXd>& m) {
  std::vector<float> out;
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index c = 0; c < m.cols(); ++c) out.push_back(static_cast<float>(m(r, c)));
  return out;
}

bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

TEST(GltfWriter, ReloadsBitForBit) {
  const auto e = tube();
  const auto path = test::temp_dir("gltf-writer") / "tube.glb";
  write_glb(path, e);
  const auto m = reload(path);
  EXPECT_EQ(m.asset.version, "2.0");
  EXPECT_EQ(m.asset.generator, "ctrlavatar test");
  ASSERT_EQ(m.meshes.size(), 1u);
  ASSERT_EQ(m.skins.size(), 1u);
  ASSERT_EQ(m.animations.size(), 1u);
  const auto& p = m.meshes[0].primitives.at(0);
  EXPECT_TRUE(same_bits(raw<float>(m, p.attributes.at("POSITION")), as_float(e.vertices)));
  EXPECT_TRUE(same_bits(raw<float>(m, p.attributes.at("NORMAL")), as_float(e.normals)));
  EXPECT_TRUE(same_bits(raw<float>(m, p.attributes.at("COLOR_0")), as_float(e.colours)));
  EXPECT_TRUE(same_bits(raw<float>(m, p.attributes.at("WEIGHTS_0")), as_float(e.skin_weights)));
  const auto joints = raw<uint8_t>(m, p.attributes.at("JOINTS_0"));
  for (Eigen::Index v = 0; v < e.vertices.rows(); ++v)
    for (int i = 0; i < 4; ++i) EXPECT_EQ(joints[static_cast<size_t>(4 * v + i)], e.skin_joints(v, i));
  const auto idx = raw<uint32_t>(m, p.indices);
  ASSERT_EQ(idx.size(), static_cast<size_t>(e.triangles.size()));
  for (size_t i = 0; i < idx.size(); ++i) EXPECT_EQ(idx[i], static_cast<uint32_t>(e.triangles.data()[i]));
  ASSERT_EQ(p.targets.size(), 2u);
  for (int k = 0; k < 2; ++k)
    EXPECT_TRUE(same_bits(raw<float>(m, p.targets[static_cast<size_t>(k)].at("POSITION")),
                          as_float(e.morph_targets.col(k))));
  EXPECT_EQ(m.meshes[0].extras.Get("targetNames").Get(1).Get<std::string>(), "squash");
  // Skeleton: names, hierarchy, rest TRS (JSON doubles round-trip exactly), inverse binds.
  for (size_t j = 0; j < 3; ++j) {
    const auto& n = m.nodes[static_cast<size_t>(m.skins[0].joints[j])];
    EXPECT_EQ(n.name, e.joint_names[j]);
    EXPECT_EQ(n.translation,
              (std::vector<double>{e.rest_local[j].translation.x(), e.rest_local[j].translation.y(),
                                   e.rest_local[j].translation.z()}));
    const auto q = e.rest_local[j].rotation.normalized();  // the writer stores the unit quaternion
    EXPECT_EQ(n.rotation, (std::vector<double>{q.x(), q.y(), q.z(), q.w()}));
  }
  EXPECT_EQ(m.nodes[0].children, std::vector<int>{1});
  EXPECT_EQ(m.nodes[1].children, std::vector<int>{2});
  std::vector<float> ibm;
  for (const auto& b : e.inverse_bind)
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) ibm.push_back(static_cast<float>(b(r, c)));
  EXPECT_TRUE(same_bits(raw<float>(m, m.skins[0].inverseBindMatrices), ibm));
  // Animation: key times f / fps, rotations, the root translation, the morph weights.
  const auto& an = m.animations[0];
  EXPECT_EQ(an.name, "bend");
  std::vector<float> times;
  for (int f = 0; f < 5; ++f) times.push_back(static_cast<float>(f / 24.0));
  bool rotations = false, translation = false, weights = false;
  for (const auto& c : an.channels) {
    const auto& s = an.samplers.at(static_cast<size_t>(c.sampler));
    EXPECT_EQ(s.interpolation, "LINEAR");
    EXPECT_TRUE(same_bits(raw<float>(m, s.input), times));
    const auto out = raw<float>(m, s.output);
    if (c.target_path == "rotation" && c.target_node == 1) {
      rotations = true;
      for (int f = 0; f < 5; ++f) {
        const auto& q = e.animations[0].rotations[static_cast<size_t>(3 * f + 1)];
        EXPECT_EQ(out[static_cast<size_t>(4 * f)], static_cast<float>(q.x()));
        EXPECT_EQ(out[static_cast<size_t>(4 * f + 3)], static_cast<float>(q.w()));
      }
    }
    if (c.target_path == "translation") {
      translation = true;
      EXPECT_EQ(c.target_node, 0);
      EXPECT_EQ(out[3 * 4 + 2], static_cast<float>(-0.03 * 4));
    }
    if (c.target_path == "weights") {
      weights = true;
      EXPECT_EQ(c.target_node, 3);  // the mesh node
      EXPECT_TRUE(same_bits(out, as_float(e.morph_weights)));
    }
  }
  EXPECT_TRUE(rotations && translation && weights);
}

TEST(GltfWriter, ValidForPlayers) {
  const auto e = tube();
  const auto path = test::temp_dir("gltf-valid") / "tube.glb";
  write_glb(path, e);
  const auto m = reload(path);
  const auto& p = m.meshes[0].primitives.at(0);
  // POSITION (and each target's POSITION) carries min/max equal to the data's.
  for (int acc : {p.attributes.at("POSITION"), p.targets[0].at("POSITION")}) {
    const auto& a = m.accessors[static_cast<size_t>(acc)];
    const auto v = raw<float>(m, acc);
    ASSERT_EQ(a.minValues.size(), 3u);
    for (int c = 0; c < 3; ++c) {
      float lo = INFINITY, hi = -INFINITY;
      for (size_t i = static_cast<size_t>(c); i < v.size(); i += 3)
        lo = std::min(lo, v[i]), hi = std::max(hi, v[i]);
      EXPECT_EQ(a.minValues[static_cast<size_t>(c)], lo);
      EXPECT_EQ(a.maxValues[static_cast<size_t>(c)], hi);
    }
  }
  // Weights sum to 1, joints index the skin.
  const auto w = raw<float>(m, p.attributes.at("WEIGHTS_0"));
  const auto j = raw<uint8_t>(m, p.attributes.at("JOINTS_0"));
  for (size_t v = 0; v < w.size() / 4; ++v) {
    EXPECT_NEAR(w[4 * v] + w[4 * v + 1] + w[4 * v + 2] + w[4 * v + 3], 1.0f, 1e-6f);
    for (int i = 0; i < 4; ++i) EXPECT_LT(j[4 * v + static_cast<size_t>(i)], m.skins[0].joints.size());
  }
  // At rest, every joint's world matrix (from the reloaded node TRS) times its inverse bind is I.
  const auto ibm = raw<float>(m, m.skins[0].inverseBindMatrices);
  Matrices4 world(3);
  for (size_t k = 0; k < 3; ++k) {
    const auto& n = m.nodes[k];
    NodeTransform t;
    t.translation = {n.translation[0], n.translation[1], n.translation[2]};
    t.rotation = Eigen::Quaterniond(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]);
    world[k] = (k ? world[k - 1] : Eigen::Matrix4d::Identity()) * t.matrix();
    Eigen::Matrix4d b;
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) b(r, c) = ibm[16 * k + static_cast<size_t>(4 * c + r)];
    EXPECT_LT((world[k] * b - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(), 1e-6) << "joint " << k;
  }
  // The skinned mesh node sits at the identity (the spec ignores its transform).
  EXPECT_TRUE(m.nodes[3].translation.empty() && m.nodes[3].rotation.empty() && m.nodes[3].matrix.empty());
  EXPECT_EQ(m.nodes[3].skin, 0);
  // Tracks bind by node name: the mesh node's name is the only object of that name.
  EXPECT_EQ(m.nodes[3].name, "tube");
  EXPECT_NE(m.scenes[0].name, "tube");
  EXPECT_NE(m.meshes[0].name, "tube");
  EXPECT_NE(m.skins[0].name, "tube");
}

TEST(GltfWriter, PlayerFollowsTheSpec) {
  const auto e = tube();
  // Frame 0 of this animation is the rest pose with the root moved by (0, 0.02, 0) and morph 1 at
  // weight 1: every vertex is rest + squash + the root offset.
  const Vertices y0 = pose_gltf_like(e, 0);
  for (Eigen::Index v = 0; v < e.vertices.rows(); ++v) {
    Eigen::Vector3d expect =
        e.vertices.row(v).transpose() + e.morph_targets.block<3, 1>(3 * v, 1) + Eigen::Vector3d(0, 0.02, 0);
    EXPECT_LT((y0.row(v).transpose() - expect).norm(), 1e-6);
  }
  // Frame 4: an independent evaluation in double (matrices built here, not by the player).
  const size_t f = 4;
  const auto& a = e.animations[0];
  Matrices4 world(3);
  for (size_t j = 0; j < 3; ++j) {
    NodeTransform t = e.rest_local[j];
    t.rotation = a.rotations[3 * f + j];
    if (j == 0) t.translation = a.translations[f];
    world[j] = (j ? world[j - 1] : Eigen::Matrix4d::Identity()) * t.matrix();
  }
  const Vertices y4 = pose_gltf_like(e, f);
  for (Eigen::Index v = 0; v < e.vertices.rows(); ++v) {
    Eigen::Vector4d x;
    x << e.vertices.row(v).transpose() + e.morph_targets.block<3, 1>(3 * v, 0), 1;  // weights (1, 0)
    Eigen::Vector4d y = Eigen::Vector4d::Zero();
    for (int i = 0; i < 4; ++i)
      y += e.skin_weights(v, i) * world[static_cast<size_t>(e.skin_joints(v, i))] *
           e.inverse_bind[static_cast<size_t>(e.skin_joints(v, i))] * x;
    EXPECT_LT((y4.row(v).transpose() - y.head<3>()).norm(), 2e-6);
  }
  EXPECT_THROW(pose_gltf_like(e, 5), std::out_of_range);
}

void expect_refused(SkinnedMeshExport e, const std::function<void(SkinnedMeshExport&)>& edit,
                    const std::string& field) {
  edit(e);
  const auto path = test::temp_dir("gltf-bad") / "bad.glb";
  try {
    write_glb(path, e);
    ADD_FAILURE() << "accepted a bad " << field;
  } catch (const std::invalid_argument& x) {
    EXPECT_NE(std::string(x.what()).find(field), std::string::npos) << x.what();
  }
  EXPECT_FALSE(std::filesystem::exists(path)) << "a refused write left a file";
}

TEST(GltfWriter, RefusesBadInputByField) {
  const auto e = tube();
  expect_refused(
      e, [](auto& x) { x.skin_weights(3, 0) += 0.1; }, "skin_weights");
  expect_refused(
      e, [](auto& x) { x.skin_joints(3, 1) = 3; }, "skin_joints");
  expect_refused(
      e, [](auto& x) { x.morph_weights(2, 1) = -0.1; }, "morph_weights");
  expect_refused(
      e, [](auto& x) { x.morph_weights(2, 1) = 1.5; }, "morph_weights");
  expect_refused(
      e,
      [](auto& x) {
        x.parents = {-1, 2, 1};
      },
      "parents");
  expect_refused(
      e,
      [](auto& x) {
        x.parents = {-1, -1, 1};
      },
      "parents");
  expect_refused(
      e, [](auto& x) { x.vertices(0, 0) = NAN; }, "vertices");
  expect_refused(
      e, [](auto& x) { x.triangles(0, 0) = 1000; }, "triangles");
  expect_refused(
      e, [](auto& x) { x.joint_names[2] = "root"; }, "joint_names");
  expect_refused(
      e, [](auto& x) { x.joint_names[2] = "tube"; }, "joint_names");  // the mesh node's name
  expect_refused(
      e, [](auto& x) { x.animations[0].rotations[4].coeffs() *= 2; }, "rotations");
  expect_refused(
      e, [](auto& x) { x.animations[0].translations.pop_back(); }, "translations");
  expect_refused(
      e, [](auto& x) { x.morph_targets.conservativeResize(30, Eigen::NoChange); }, "morph_targets");
  expect_refused(
      e, [](auto& x) { x.colours(0, 0) = 2; }, "colours");
}

}  // namespace
}  // namespace ctrlavatar::geometry
