#pragma once
// The canonical pose of the method and bone transforms relative to it (REFERENCE.md):
//   T_rel_j = T_j(theta) · T_j(theta_canonical)^-1,
// so canonical space is the body in its canonical pose, not at rest. For SMPL-X the canonical
// ("Da") pose opens the hips ±30° about z (legs apart, so they do not touch) and the jaw 0.2 rad;
// for another rig it is its rest pose with the joints its description opens.
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geometry/body/body_model.hpp"

namespace ctrlavatar::geometry {

// SMPL-X's 55 joints x 3 axis-angle values of the canonical pose (rotations relative to identity
// rest rotations): left hip +30° and right hip -30° about z, jaw 0.2 rad about x.
std::vector<float> smplx_canonical_axis_angles();

// A rig's rest rotations (as axis-angle), with each named joint's local rotation replaced by the
// given axis-angle: the per-rig description of its canonical pose. An unknown name throws.
std::vector<float> canonical_axis_angles(const BodyModel& model,
                                         const std::map<std::string, Eigen::Vector3d>& opened);

// T_rel_j = posed_j · canonical_j^-1 for J 3x4 affine transforms (12 floats each).
std::vector<float> relative_transforms(const std::vector<float>& posed, const std::vector<float>& canonical);

}  // namespace ctrlavatar::geometry
