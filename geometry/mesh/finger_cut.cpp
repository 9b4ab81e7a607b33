// Finger pieces beyond the knuckle cuts. See finger_cut.hpp.
#include "geometry/mesh/finger_cut.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "geometry/mesh/mesh_topology.hpp"

namespace ctrlavatar::geometry {
namespace {

double distance_to_segment(const Eigen::Vector3d& x, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((x - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (x - (a + t * ab)).norm();
}

}  // namespace

int FingerCut::fingers_apart() const {
  int apart = 0;
  for (int p : piece_of_finger)
    if (p >= 0 && std::count(piece_of_finger.begin(), piece_of_finger.end(), p) == 1) ++apart;
  return apart;
}

bool FingerCut::separate() const {
  const int n = static_cast<int>(piece_of_finger.size());
  return pieces == n && fingers_apart() == n;
}

FingerCut cut_fingers(const Vertices& vertices, const Triangles& triangles,
                      const std::vector<FingerChain>& fingers, const FingerCutOptions& options) {
  if (!(options.reach > 0) || !std::isfinite(options.reach))
    throw std::invalid_argument("cut_fingers: reach must be a positive number");
  if (!(options.cut_fraction >= 0 && options.cut_fraction < 1))
    throw std::invalid_argument("cut_fingers: cut_fraction must be in [0, 1)");
  if (!(options.min_piece_fraction >= 0 && options.min_piece_fraction < 1))
    throw std::invalid_argument("cut_fingers: min_piece_fraction must be in [0, 1)");
  for (size_t f = 0; f < fingers.size(); ++f) {
    const auto& c = fingers[f].points;
    if (c.size() < 2 || !((c[1] - c[0]).norm() > 0))
      throw std::invalid_argument(
          "cut_fingers: finger " + std::to_string(f) +
          " needs a chain of two or more points with a first segment of non-zero length");
  }
  const Eigen::Index nv = vertices.rows();
  for (Eigen::Index t = 0; t < triangles.rows(); ++t)
    for (int k = 0; k < 3; ++k)
      if (triangles(t, k) < 0 || triangles(t, k) >= nv)
        throw std::invalid_argument("cut_fingers: triangle " + std::to_string(t) +
                                    " indexes past the vertices");

  // The owner of every vertex within reach of a chain, and whether it lies beyond that finger's cut.
  std::vector<int> owner(static_cast<size_t>(nv), -1);
  std::vector<bool> beyond(static_cast<size_t>(nv), false);
  for (Eigen::Index v = 0; v < nv; ++v) {
    const Eigen::Vector3d x = vertices.row(v).transpose();
    double best = std::numeric_limits<double>::infinity();
    int who = -1;
    for (size_t f = 0; f < fingers.size(); ++f) {
      const auto& c = fingers[f].points;
      for (size_t s = 0; s + 1 < c.size(); ++s) {
        const double d = distance_to_segment(x, c[s], c[s + 1]);
        if (d < best) best = d, who = static_cast<int>(f);
      }
    }
    if (who < 0 || best > options.reach) continue;
    const auto& c = fingers[static_cast<size_t>(who)].points;
    const Eigen::Vector3d u = (c[1] - c[0]).normalized();
    const Eigen::Vector3d cut = c[0] + options.cut_fraction * (c[1] - c[0]);
    owner[static_cast<size_t>(v)] = who;
    beyond[static_cast<size_t>(v)] = (x - cut).dot(u) > 0;
  }

  std::vector<bool> keep(static_cast<size_t>(triangles.rows()), false);
  std::vector<double> area(static_cast<size_t>(triangles.rows()), 0.0);
  for (Eigen::Index t = 0; t < triangles.rows(); ++t) {
    bool all = true;
    for (int k = 0; k < 3; ++k) all = all && beyond[static_cast<size_t>(triangles(t, k))];
    if (!all) continue;
    keep[static_cast<size_t>(t)] = true;
    const Eigen::Vector3d a = vertices.row(triangles(t, 0)).transpose(),
                          b = vertices.row(triangles(t, 1)).transpose(),
                          c = vertices.row(triangles(t, 2)).transpose();
    area[static_cast<size_t>(t)] = 0.5 * (b - a).cross(c - a).norm();
  }
  int count = 0;
  const std::vector<int> component = triangle_components(triangles, keep, count);

  FingerCut out;
  std::vector<double> component_area(static_cast<size_t>(count), 0.0);
  for (size_t t = 0; t < component.size(); ++t)
    if (component[t] >= 0)
      component_area[static_cast<size_t>(component[t])] += area[t], out.cut_area += area[t];
  // Pieces in component order (deterministic); crumbs map to −1.
  std::vector<int> piece_of_component(static_cast<size_t>(count), -1);
  for (int c = 0; c < count; ++c) {
    if (component_area[static_cast<size_t>(c)] >= options.min_piece_fraction * out.cut_area &&
        component_area[static_cast<size_t>(c)] > 0) {
      piece_of_component[static_cast<size_t>(c)] = out.pieces++;
      out.piece_area.push_back(component_area[static_cast<size_t>(c)]);
    } else {
      ++out.crumbs;
    }
  }
  // Each finger's piece: where most of its own cut area lies (a triangle belongs to the owner of
  // its first vertex: all three lie beyond their owners' cuts, and owners change only across a gap).
  std::vector<std::vector<double>> share(fingers.size(),
                                         std::vector<double>(static_cast<size_t>(out.pieces), 0.0));
  for (size_t t = 0; t < component.size(); ++t) {
    if (component[t] < 0) continue;
    const int p = piece_of_component[static_cast<size_t>(component[t])];
    if (p < 0) continue;
    const int f = owner[static_cast<size_t>(triangles(static_cast<Eigen::Index>(t), 0))];
    share[static_cast<size_t>(f)][static_cast<size_t>(p)] += area[t];
  }
  out.piece_of_finger.assign(fingers.size(), -1);
  for (size_t f = 0; f < fingers.size(); ++f) {
    double best = 0;
    for (int p = 0; p < out.pieces; ++p)
      if (share[f][static_cast<size_t>(p)] > best)
        best = share[f][static_cast<size_t>(p)], out.piece_of_finger[f] = p;
  }
  return out;
}

}  // namespace ctrlavatar::geometry
