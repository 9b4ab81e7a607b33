#pragma once
// Writing an engine-ready skinned glTF 2.0 binary (.glb, via tinygltf) from a plain struct, and a
// host player that evaluates the written data the way any glTF client does.
//
// What the file holds (docs/formats.md, "The exported glb"):
//   nodes 0..J-1   the joints, in the struct's order, each with its rest local T·R·S; roots in the scene
//   node J         the skinned mesh node, named `name` (identity transform, as the spec asks of a
//                  skinned mesh); the scene, mesh and skin are `name`_scene/_mesh/_skin, so a player
//                  binding the morph weights track by node name finds only this node
//   mesh           one TRIANGLES primitive: POSITION (rest pose, with min/max), NORMAL, COLOR_0,
//                  JOINTS_0 / WEIGHTS_0 (top 4, sum 1), TEXCOORD_0 with a baked base colour
//                  texture (when given), and K morph targets (POSITION offsets only,
//                  so three.js r111 can blend all 8) named in mesh.extras.targetNames
//   skin           the joints and their inverse bind matrices
//   animation      one per motion: LINEAR keys at frame / fps; rotation channels on every joint,
//                  translation channels on the root and on any joint whose offset moves, and a
//                  weights channel on the mesh node (F × K values in [0, 1])
// Units are metres and +Y is up (glTF's convention); the caller supplies data already in that frame.
//
// The player (pose_gltf_like) does what the glTF spec prescribes, from the values as stored
// (rounded to float):
//   p_v   = rest_v + Σ_k w_fk · target_kv                               (morphs in the rest pose)
//   G_j   = G_parent(j) · T(t_j) · R(q_j) · S(s_j)                        (node hierarchy)
//   y_v   = Σ_{i<4} weight_vi · G_{joint_vi} · IBM_{joint_vi} · [p_v; 1]  (skinning)
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/StdVector>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "geometry/io/image_io.hpp"
#include "geometry/io/node_transform.hpp"
#include "geometry/mesh/mesh.hpp"

namespace ctrlavatar::geometry {

using JointIndices4 = Eigen::Matrix<int32_t, Eigen::Dynamic, 4, Eigen::RowMajor>;
using JointWeights4 = Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>;

struct GltfAnimationExport {
  std::string name = "motion";
  double fps = 30.0;
  size_t frames = 0;
  // frames × joints local rotations, row f·J + j (unit quaternions; signs made continuous on write).
  std::vector<Eigen::Quaterniond> rotations;
  // The joints whose local translation is animated (the root first, by convention), and frames ×
  // translated_joints.size() translations, row f·T + i.
  std::vector<int> translated_joints;
  std::vector<Eigen::Vector3d> translations;
};

struct SkinnedMeshExport {
  std::string name = "avatar";            // the mesh node's name (unique in the file)
  std::string generator = "ctrlavatar";   // asset.generator
  std::string rest_pose_note;             // asset.extras.rest_pose: what the rest pose is
  Vertices vertices;                      // V × 3, rest pose, metres, +Y up
  Triangles triangles;                    // counter-clockwise seen from outside
  Eigen::MatrixXd colours;                // V × 3 or V × 4 linear RGB(A) in [0, 1]; empty: none
  Vertices normals;                       // V × 3 unit; empty: none
  std::vector<std::string> joint_names;   // unique, non-empty
  std::vector<int> parents;               // -1 for the root (exactly one root)
  std::vector<NodeTransform> rest_local;  // per joint, its rest local transform
  std::vector<Eigen::Matrix4d, Eigen::aligned_allocator<Eigen::Matrix4d>> inverse_bind;  // per joint
  JointIndices4 skin_joints;             // V × 4, each < J; unused slots: weight 0
  JointWeights4 skin_weights;            // V × 4, ≥ 0, each row sums to 1
  Eigen::MatrixXd morph_targets;         // (3V) × K position offsets (row 3v + axis); K = 0: none
  std::vector<std::string> morph_names;  // K names (may be empty: "corrective_k")
  std::vector<GltfAnimationExport> animations;
  Eigen::MatrixXd morph_weights;  // frames × K per frame of animations[0], each in [0, 1]

  size_t vertex_count() const { return static_cast<size_t>(vertices.rows()); }
  size_t joint_count() const { return joint_names.size(); }
  size_t morph_count() const { return static_cast<size_t>(morph_targets.cols()); }

  // The baked base colour (docs/formats.md, "The exported glb's texture atlas"): TEXCOORD_0 and a PNG
  // embedded through a bufferView, as material 0's baseColorTexture (metallic 0, roughness 1).
  Eigen::MatrixXd uvs;   // V × 2 glTF UVs (u right, v down from the image's top row); empty: none
  RgbImage base_colour;  // sRGB; width 0: none (then no material is written); needs uvs
};

// Throws std::invalid_argument naming the field and what is wrong (sizes, indices, non-finite
// values, weights that are negative or do not sum to 1 within 1e-5, non-unit quaternions, morph
// weights outside [0, 1], a joint hierarchy with a cycle or not exactly one root).
void validate_export(const SkinnedMeshExport& e);

// Validates, builds the glTF and writes it as a .glb (written to a temporary name, then renamed).
void write_glb(const std::filesystem::path& path, const SkinnedMeshExport& e);

// The posed vertices of frame `frame` of animations[animation], played back as a glTF player
// does from the values as stored (floats). Throws std::out_of_range for a frame or animation
// that does not exist.
Vertices pose_gltf_like(const SkinnedMeshExport& e, size_t frame, size_t animation = 0);
// The joint world matrices G_j of that frame (the same playback).
std::vector<Eigen::Matrix4d, Eigen::aligned_allocator<Eigen::Matrix4d>> gltf_joint_world(
    const SkinnedMeshExport& e, size_t frame, size_t animation = 0);

}  // namespace ctrlavatar::geometry
