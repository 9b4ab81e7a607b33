#include "geometry/io/node_transform.hpp"

namespace ctrlavatar::geometry {

Eigen::Matrix4d NodeTransform::matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = rotation.normalized().toRotationMatrix() * scale.asDiagonal();
  m.topRightCorner<3, 1>() = translation;
  return m;
}

}  // namespace ctrlavatar::geometry
