#pragma once
// A node's local transform as glTF stores it: translation, rotation and scale kept apart, so that
// one component can be replaced (an animation channel, a SMPL-X joint rotation) and the others
// kept. matrix() = T · R · S. The glTF reader returns it; body models use it as a joint's rest
// transform (geometry/body/body_model.hpp).
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace ctrlavatar::geometry {

struct NodeTransform {
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();
  Eigen::Matrix4d matrix() const;  // T * R * S
};

}  // namespace ctrlavatar::geometry
