#pragma once
// Per-vertex body-part labels (body, face, left hand, right hand) for models that ship none.
// The hands are the subtrees under the wrist joints and the face the subtree under the head, found
// by joint name (SMPL-X "left_wrist", glTF/Unreal "hand_l", Mixamo "LeftHand", ...); each vertex
// takes the part that carries most of its skinning weight.
#include <vector>

#include "geometry/body/body_model.hpp"

namespace ctrlavatar::geometry {

// The part each joint belongs to (Body when no name matches).
std::vector<BodyPart> joint_parts(const BodyModel& model);
std::vector<BodyPart> part_labels_from_weights(const BodyModel& model);

}  // namespace ctrlavatar::geometry
