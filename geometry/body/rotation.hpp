#pragma once
// Rotation helpers shared by poses, loaders and kinematics, in double precision.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include "geometry/body/body_model.hpp"

namespace ctrlavatar::geometry {

// Rodrigues' formula: the rotation by |r| radians about r/|r| (identity for r = 0; a Taylor
// expansion keeps it exact near zero).
Eigen::Matrix3d rodrigues(const Eigen::Vector3d& axis_angle);
// The inverse: the axis-angle vector of a rotation matrix, angle in [0, π].
Eigen::Vector3d axis_angle_from_matrix(const Eigen::Matrix3d& r);
// The rotation that takes coordinates in a frame with `from` up to a frame with `to` up, both
// right-handed with the same forward convention (Z-up → Y-up is −90° about X: +Z becomes +Y).
Eigen::Matrix3d up_axis_change(UpAxis from, UpAxis to);

}  // namespace ctrlavatar::geometry
