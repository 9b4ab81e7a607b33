#pragma once
// The one body-model type every source (SMPL-X .npz, skinned glTF, the built-in body) loads into.
//
// Skinning follows glTF's convention, which covers SMPL-X as a special case:
//   world_j = (parent_j < 0 ? root_frame_j : world_parent) * local_j        (forward kinematics)
//   T_j     = world_j * inverse_bind_j                                        (skinning transform)
//   x       = Σ_j w_j(x) T_j [x_rest; 1]                                      (linear blend skinning)
// local_j is the joint's rest transform (T·R·S) unless a pose replaces parts of it. For SMPL-X the
// rest rotations are identity, the rest translations come from the joint regressor applied to the
// shaped template, and inverse_bind_j is the inverse of the rest world matrix, so T_j = I at rest.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/SparseCore>

#include <cstdint>
#include <string>
#include <vector>

#include "geometry/io/node_transform.hpp"
#include "geometry/mesh/mesh.hpp"

namespace ctrlavatar::geometry {

enum class UpAxis { Y, Z };
const char* up_axis_name(UpAxis up);  // "Y" / "Z"

enum class BodyPart : uint8_t { Body = 0, Face = 1, LeftHand = 2, RightHand = 3 };
const char* body_part_name(BodyPart p);

// A joint's local transform, kept as translation, rotation and scale so a pose can replace one
// component (an animation channel, a SMPL-X rotation) and keep the others.
using RestTransform = NodeTransform;

struct Joint {
  std::string name;
  int parent = -1;  // index into BodyModel::joints, -1 for a root
  RestTransform rest;
  // For a root only: the fixed transform of whatever lies above it (non-joint glTF nodes), in
  // the model frame. Identity for SMPL-X.
  Eigen::Matrix4d root_frame = Eigen::Matrix4d::Identity();
  Eigen::Matrix4d inverse_bind = Eigen::Matrix4d::Identity();
};

// Per-vertex influences in compressed-row form: vertex v uses entries [offsets[v], offsets[v+1]).
// Any number of influences per vertex; weights of each vertex sum to 1 (checked by validate()).
struct SkinningWeights {
  std::vector<uint32_t> offsets{0};
  std::vector<int32_t> joints;
  std::vector<double> weights;

  size_t vertex_count() const { return offsets.size() - 1; }
  size_t max_influences() const;
  // Drops entries with |w| <= drop_at_or_below (exact zeros by default).
  static SkinningWeights from_dense(const Eigen::MatrixXd& dense, double drop_at_or_below = 0.0);
  Eigen::MatrixXd to_dense(size_t joint_count) const;  // vertices × joints
};

// Scales each vertex's weights to sum to exactly 1 (in double); loaders call it after validate()
// has checked the sums are close, so rigid motions of all joints stay rigid.
void normalise_weights(SkinningWeights& w);

// Linear blend shapes: offsets = directions * coefficients, with directions (3·V) × K and row
// 3·v + axis. Empty (K = 0) when the model has none.
struct BlendShapes {
  Eigen::MatrixXd directions;
  std::vector<std::string> names;  // one per column, may be empty
  size_t count() const { return static_cast<size_t>(directions.cols()); }
};

// Joints on one root-to-leaf chain. Body rigs nest ~25 deep (SMPL-X: 21 to a fingertip); a
// deeper chain is refused by name, so that no walk up or down a skeleton can run away.
constexpr size_t kMaxJointDepth = 1024;

struct BodyModel {
  std::string name;    // "smplx-neutral", the glTF skin name, "builtin"
  std::string source;  // the file it came from (empty for the built-in body)
  std::vector<Joint> joints;
  Vertices template_vertices;  // rest positions in the model frame
  Triangles triangles;         // counter-clockwise seen from outside
  SkinningWeights weights;
  BlendShapes shape;             // identity (SMPL-X betas, glTF morph targets)
  BlendShapes expression;        // face expression (SMPL-X psi)
  BlendShapes pose_correctives;  // SMPL-X posedirs: columns 9·(j-1)+3·r+c multiply (R_j - I)[r][c]
  // When non-empty (joints × vertices), rest joint positions follow the shaped template:
  // position_j = regressor_j · vertices, and rest translations/inverse binds are derived from them.
  Eigen::SparseMatrix<double, Eigen::RowMajor> joint_regressor;
  std::vector<BodyPart> part_labels;  // one per vertex
  double metres_per_unit = 1.0;
  UpAxis up = UpAxis::Y;
  // The model frame in the source's scene (glTF: the skinned mesh node's world matrix).
  Eigen::Matrix4d model_to_scene = Eigen::Matrix4d::Identity();

  size_t vertex_count() const { return static_cast<size_t>(template_vertices.rows()); }
  size_t joint_count() const { return joints.size(); }
  // Index of the joint with this name, or -1.
  int find_joint(const std::string& joint_name) const;
  // Throws LoadError (file = source, field = the offending part) if any part is inconsistent:
  // sizes, parent indices, cycles and chains deeper than kMaxJointDepth, triangle and influence indices,
  // non-finite values, weights that do not sum to 1 within `weight_tolerance`.
  void validate(double weight_tolerance = 1e-3) const;
  // Every joint's depth (a root is 1), in O(joints) without recursion. Throws LoadError (file =
  // source) for a parent out of range, a cycle in the parent links, or a chain deeper than
  // kMaxJointDepth.
  std::vector<size_t> joint_depths() const;
};

}  // namespace ctrlavatar::geometry
