#pragma once
// What the synthesizer needs to know about any rig (SMPL-X, glTF skin, the built-in body) in
// SMPL-X terms: which rig joint plays each SMPL-X joint, which body segment (torso, upper arm,
// thigh, ...) each rig joint moves, the body's up/front/left axes in the model frame, and its
// height. Garment regions, folds and textures are defined on these, never on joint names.
#include <array>
#include <string>
#include <utility>
#include <vector>

#include "geometry/body/body_model.hpp"
#include "geometry/body/kinematics.hpp"

namespace ctrlavatar::geometry {

enum class Segment : uint8_t { Head, Neck, Torso, Pelvis, UpperArm, Forearm, Hand, Thigh, Shin, Foot };
constexpr int kSegmentCount = 10;
enum class Side : uint8_t { Centre, Left, Right };

struct BodyRegions {
  std::array<int, 55> rig_joint{};     // SMPL-X joint index → rig joint index, -1 when the rig has none
  std::vector<Segment> joint_segment;  // per rig joint (unmapped joints inherit their parent's)
  std::vector<Side> joint_side;
  Matrices4 rest_world;             // rig joints at rest (model frame)
  Eigen::Vector3d up, front, left;  // unit axes in the model frame (scene +Y, +Z, +X)
  double height = 0;                // extent of the rest mesh along `up`, model units
  double scale = 1;                 // height / 1.70: model units per metre of a 1.70 m adult

  // The rest position of a SMPL-X joint (throws std::invalid_argument when the rig lacks it).
  Eigen::Vector3d rest_position(int smplx_joint) const;
  // The posed position of a SMPL-X joint from the rig's posed world matrices.
  Eigen::Vector3d posed_position(int smplx_joint, const Matrices4& world) const;
  bool has(int smplx_joint) const { return rig_joint[static_cast<size_t>(smplx_joint)] >= 0; }
  double height_of(const Eigen::Vector3d& p) const { return up.dot(p); }
};

// SMPL-X joint indices used by name below.
namespace smplx_joint {
constexpr int pelvis = 0, left_hip = 1, right_hip = 2, spine1 = 3, left_knee = 4, right_knee = 5, spine2 = 6,
              left_ankle = 7, right_ankle = 8, spine3 = 9, left_foot = 10, right_foot = 11, neck = 12,
              left_collar = 13, right_collar = 14, head = 15, left_shoulder = 16, right_shoulder = 17,
              left_elbow = 18, right_elbow = 19, left_wrist = 20, right_wrist = 21, jaw = 22;
}

// `rig_from_smplx`: (SMPL-X name, rig joint name) pairs; empty for a rig whose joints carry the
// SMPL-X names (SMPL-X .npz, the built-in body). Throws std::invalid_argument when the rig lacks
// a joint the synthesizer needs (pelvis, hips, knees, ankles, spine3, neck, head, shoulders,
// elbows, wrists) or a pair names a joint it does not have.
BodyRegions body_regions(const BodyModel& body,
                         const std::vector<std::pair<std::string, std::string>>& rig_from_smplx = {});

// Per vertex, the summed skinning weight of each segment (vertices × kSegmentCount).
Eigen::MatrixXd segment_weights(const BodyRegions& regions, const SkinningWeights& weights);
// Per vertex, the summed skinning weight of the joints with the given segments and side (joints
// of the centre side count for either side).
std::vector<double> membership(const BodyRegions& regions, const SkinningWeights& weights,
                               const std::vector<Segment>& segments, Side side);

}  // namespace ctrlavatar::geometry
