#pragma once
// Signed distance fields of analytic shapes and mesh measures shared by the isosurface, topology
// and decimation tests.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <functional>
#include <vector>

#include "geometry/mesh/isosurface.hpp"

namespace ctrlavatar::test {

using Point = Eigen::Vector3d;
using Sdf = std::function<double(const Point&)>;

inline geometry::ScalarField batched(Sdf sdf) {
  return [sdf](const double* xyz, size_t count, double* values) {
    for (size_t i = 0; i < count; ++i) values[i] = sdf(Point(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]));
  };
}

inline Sdf sphere_sdf(Point centre, double radius) {
  return [=](const Point& p) { return (p - centre).norm() - radius; };
}

// About the z axis: ring radius R, tube radius r.
inline Sdf torus_sdf(double R, double r) {
  return [=](const Point& p) { return std::hypot(std::hypot(p.x(), p.y()) - R, p.z()) - r; };
}

inline Sdf box_sdf(Point centre, Point half) {
  return [=](const Point& p) {
    const Point q = (p - centre).cwiseAbs() - half;
    return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
  };
}

inline Sdf capsule_sdf(Point a, Point b, double radius) {
  return [=](const Point& p) {
    const Point ab = b - a;
    const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    return (p - (a + t * ab)).norm() - radius;
  };
}

inline Sdf union_sdf(std::vector<Sdf> parts) {
  return [parts](const Point& p) {
    double d = parts[0](p);
    for (size_t i = 1; i < parts.size(); ++i) d = std::min(d, parts[i](p));
    return d;
  };
}

// A hand-like test shape: a palm block (top at y = kPalmTop) with five fingers 1.6 cm thick,
// 6 mm apart, 7 cm long, pointing +y.
struct FingerHand {
  static constexpr double kPalmTop = 0.0;
  static constexpr double kFingerRadius = 0.008;
  static constexpr double kGap = 0.006;
  static constexpr double kLength = 0.07;
  static double pitch() { return 2 * kFingerRadius + kGap; }
  static Sdf sdf() {
    std::vector<Sdf> parts;
    const double width = 4 * pitch() + 2 * kFingerRadius;
    parts.push_back(box_sdf(Point(0, kPalmTop - 0.04, 0), Point(width / 2, 0.04, 0.012)));
    for (int f = 0; f < 5; ++f) {
      const double x = (f - 2) * pitch();
      parts.push_back(
          capsule_sdf(Point(x, kPalmTop - 0.01, 0), Point(x, kPalmTop + kLength, 0), kFingerRadius));
    }
    return union_sdf(parts);
  }
  static geometry::IsosurfaceOptions options(double cell) {
    geometry::IsosurfaceOptions o;
    o.lower = Point(-0.08, -0.1, -0.03);
    o.upper = Point(0.08, 0.1, 0.03);
    o.cell_size = cell;
    return o;
  }
};

inline double signed_volume(const geometry::Vertices& v, const geometry::Triangles& t) {
  double volume = 0;
  for (Eigen::Index f = 0; f < t.rows(); ++f)
    volume += v.row(t(f, 0)).dot(v.row(t(f, 1)).cross(v.row(t(f, 2)))) / 6.0;
  return volume;
}

inline double surface_area(const geometry::Vertices& v, const geometry::Triangles& t) {
  double area = 0;
  for (Eigen::Index f = 0; f < t.rows(); ++f)
    area += 0.5 * (v.row(t(f, 1)) - v.row(t(f, 0))).cross(v.row(t(f, 2)) - v.row(t(f, 0))).norm();
  return area;
}

inline double max_abs_sdf(const geometry::Vertices& v, const Sdf& sdf) {
  double worst = 0;
  for (Eigen::Index i = 0; i < v.rows(); ++i) worst = std::max(worst, std::abs(sdf(v.row(i).transpose())));
  return worst;
}

// Triangles whose centroid is above y (fingers once the palm is cut away).
inline std::vector<bool> above_y(const geometry::Vertices& v, const geometry::Triangles& t, double y) {
  std::vector<bool> keep(static_cast<size_t>(t.rows()));
  for (Eigen::Index f = 0; f < t.rows(); ++f)
    keep[static_cast<size_t>(f)] = (v(t(f, 0), 1) + v(t(f, 1), 1) + v(t(f, 2), 1)) / 3 > y;
  return keep;
}

}  // namespace ctrlavatar::test
