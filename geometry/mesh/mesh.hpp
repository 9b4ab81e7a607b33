#pragma once
// The indexed mesh types every mesh algorithm works on: vertices (double, one row per vertex) and
// triangles (three vertex indices, counter-clockwise seen from outside), and the two measures
// several of them share.
//   vertex normal n_v  = normalize(Σ_{f ∋ v} (b − a) × (c − a))     (area-weighted face normals)
//   triangle quality q = 4√3 · area / (|ab|² + |bc|² + |ca|²)        (1 equilateral, 0 degenerate)
#include <Eigen/Core>
#include <Eigen/Geometry>  // cross products in every user

#include <cstdint>

namespace ctrlavatar::geometry {

using Vertices = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using Triangles = Eigen::Matrix<int32_t, Eigen::Dynamic, 3, Eigen::RowMajor>;

// Area-weighted vertex normals, unit length; zero for a vertex no triangle uses.
Vertices vertex_normals(const Vertices& vertices, const Triangles& triangles);

// 4√3·area / Σ edge², in [0, 1]; 0 for a degenerate triangle.
double triangle_quality(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c);

}  // namespace ctrlavatar::geometry
