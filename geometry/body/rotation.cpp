#include "geometry/body/rotation.hpp"

#include <cmath>

namespace ctrlavatar::geometry {

Eigen::Matrix3d rodrigues(const Eigen::Vector3d& r) {
  const double theta2 = r.squaredNorm();
  Eigen::Matrix3d k;
  k << 0, -r.z(), r.y(), r.z(), 0, -r.x(), -r.y(), r.x(), 0;
  // R = I + a K + b K², with a = sin θ/θ and b = (1 − cos θ)/θ², K the cross matrix of r.
  double a, b;
  if (theta2 < 1e-12) {
    a = 1.0 - theta2 / 6.0;
    b = 0.5 - theta2 / 24.0;
  } else {
    const double theta = std::sqrt(theta2);
    a = std::sin(theta) / theta;
    b = (1.0 - std::cos(theta)) / theta2;
  }
  return Eigen::Matrix3d::Identity() + a * k + b * k * k;
}

Eigen::Vector3d axis_angle_from_matrix(const Eigen::Matrix3d& r) {
  const Eigen::AngleAxisd aa(r);
  return aa.axis() * aa.angle();
}

Eigen::Matrix3d up_axis_change(UpAxis from, UpAxis to) {
  if (from == to) return Eigen::Matrix3d::Identity();
  Eigen::Matrix3d m;
  if (from == UpAxis::Z)  // (x, y, z) → (x, z, −y)
    m << 1, 0, 0, 0, 0, 1, 0, -1, 0;
  else  // Y-up → Z-up: (x, y, z) → (x, −z, y)
    m << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  return m;
}

}  // namespace ctrlavatar::geometry
