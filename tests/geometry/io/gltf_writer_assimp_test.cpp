// assimp (an independent glTF 2.0 importer, Debian's libassimp) reads the written glb: one mesh with
// the vertices, colours, 3 bones whose offset matrices are our inverse binds and whose weights are
// ours, 2 morph targets (anim meshes) with our offsets, and one animation with a channel per joint
// and one morph channel.
#include <gtest/gtest.h>

#include <assimp/Importer.hpp>
#include <assimp/scene.h>

#include "tests/geometry/io/gltf_writer_fixture.hpp"
#include "tests/support/test_context.hpp"

namespace ctrlavatar::geometry {
namespace {

TEST(GltfWriterAssimp, AnIndependentImporterReadsTheSkinMorphsAndAnimation) {
  const auto e = tube();
  const auto path = test::temp_dir("gltf-assimp") / "tube.glb";
  write_glb(path, e);
  Assimp::Importer importer;
  const aiScene* s = importer.ReadFile(path.string(), 0);
  ASSERT_NE(s, nullptr) << importer.GetErrorString();
  ASSERT_EQ(s->mNumMeshes, 1u);
  const aiMesh* m = s->mMeshes[0];
  ASSERT_EQ(m->mNumVertices, static_cast<unsigned>(e.vertex_count()));
  for (unsigned v = 0; v < m->mNumVertices; ++v) {
    EXPECT_EQ(m->mVertices[v].x, static_cast<float>(e.vertices(v, 0)));
    EXPECT_EQ(m->mVertices[v].y, static_cast<float>(e.vertices(v, 1)));
    EXPECT_EQ(m->mVertices[v].z, static_cast<float>(e.vertices(v, 2)));
  }
  EXPECT_TRUE(m->HasVertexColors(0));
  EXPECT_TRUE(m->HasNormals());
  EXPECT_EQ(m->mNumFaces, static_cast<unsigned>(e.triangles.rows()));
  ASSERT_EQ(m->mNumBones, 3u);
  for (unsigned b = 0; b < m->mNumBones; ++b) {
    const aiBone* bone = m->mBones[b];
    const auto it = std::find(e.joint_names.begin(), e.joint_names.end(), std::string(bone->mName.C_Str()));
    ASSERT_NE(it, e.joint_names.end()) << bone->mName.C_Str();
    const size_t j = static_cast<size_t>(it - e.joint_names.begin());
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c)
        EXPECT_NEAR(bone->mOffsetMatrix[r][c], e.inverse_bind[j](r, c), 1e-6) << bone->mName.C_Str();
    for (unsigned i = 0; i < bone->mNumWeights; ++i) {
      const unsigned v = bone->mWeights[i].mVertexId;
      double ours = 0;
      for (int k = 0; k < 4; ++k)
        if (e.skin_joints(v, k) == static_cast<int>(j)) ours += e.skin_weights(v, k);
      EXPECT_NEAR(bone->mWeights[i].mWeight, ours, 1e-6);
    }
  }
  ASSERT_EQ(m->mNumAnimMeshes, 2u);
  for (unsigned k = 0; k < 2; ++k)
    for (unsigned v = 0; v < m->mNumVertices; ++v)
      for (int c = 0; c < 3; ++c) {
        // assimp stores a target as absolute positions (rest + offset).
        const double expect = e.vertices(v, c) + e.morph_targets(3 * v + static_cast<unsigned>(c), k);
        EXPECT_NEAR(m->mAnimMeshes[k]->mVertices[v][static_cast<unsigned>(c)], expect, 1e-6);
      }
  ASSERT_EQ(s->mNumAnimations, 1u);
  const aiAnimation* a = s->mAnimations[0];
  EXPECT_EQ(std::string(a->mName.C_Str()), "bend");
  EXPECT_EQ(a->mNumChannels, 3u);
  EXPECT_EQ(a->mNumMorphMeshChannels, 1u);
}

}  // namespace
}  // namespace ctrlavatar::geometry
