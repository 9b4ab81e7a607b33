#include "geometry/mesh/mesh.hpp"

#include <Eigen/Geometry>

#include <cmath>

namespace ctrlavatar::geometry {

Vertices vertex_normals(const Vertices& v, const Triangles& t) {
  Vertices n = Vertices::Zero(v.rows(), 3);
  for (Eigen::Index f = 0; f < t.rows(); ++f) {
    const Eigen::Vector3d a = v.row(t(f, 0)), b = v.row(t(f, 1)), c = v.row(t(f, 2));
    const Eigen::RowVector3d fn = (b - a).cross(c - a).transpose();  // length = 2 × area
    for (int k = 0; k < 3; ++k) n.row(t(f, k)) += fn;
  }
  for (Eigen::Index i = 0; i < n.rows(); ++i) {
    const double len = n.row(i).norm();
    if (len > 0) n.row(i) /= len;
  }
  return n;
}

double triangle_quality(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const double edges = (b - a).squaredNorm() + (c - b).squaredNorm() + (a - c).squaredNorm();
  if (edges == 0) return 0;
  return 2 * std::sqrt(3.0) * (b - a).cross(c - a).norm() /
         edges;  // 4√3·area / Σ edge², area = |ab × ac| / 2
}

}  // namespace ctrlavatar::geometry
