#pragma once
// Quadric-error edge collapse (Garland–Heckbert) down to a vertex budget, keeping a closed
// 2-manifold closed and of the same genus: a collapse is refused when it breaks the link
// condition, flips or squeezes a neighbouring triangle, or would leave a vertex of valence < 3.
#include <Eigen/Core>

#include <functional>

#include "geometry/mesh/mesh.hpp"

namespace ctrlavatar::geometry {

struct DecimationOptions {
  size_t target_vertices = 20000;
  // Optional per-position multiplier of the quadric error (> 1 keeps more detail there, e.g. hands
  // and face); empty = uniform.
  std::function<double(const Eigen::Vector3d&)> importance;
  // Refuse collapses leaving a triangle of quality 4 sqrt(3) area / (sum of squared edges) below
  // this (1 = equilateral), unless the worst triangle around the edge was already worse (so the
  // input's slivers can be collapsed away).
  double min_triangle_quality = 0.1;
  double max_normal_change_degrees = 60;  // refuse collapses turning a triangle's normal further
  // Test only: the link condition is what keeps the genus; disabling it shows what it guards.
  bool check_link_condition = true;
};

// Decimates in place (vertices no triangle uses are dropped, the rest keep their relative order).
// Deterministic (ties broken by vertex index). Stops early (and says so in the result) when no
// admissible collapse is left above the budget. Throws std::invalid_argument for an index out of
// range or a target below 4.
struct DecimationResult {
  size_t collapses = 0;
  bool reached_target = false;
};
DecimationResult decimate(Vertices& vertices, Triangles& triangles, const DecimationOptions& options);

}  // namespace ctrlavatar::geometry
