// Edge flips and tangential relaxation with validity guards. See mesh_relaxation.hpp.
#include "geometry/mesh/mesh_relaxation.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace ctrlavatar::geometry {
namespace {

using V3 = Eigen::Vector3d;

class Relaxer {
 public:
  Relaxer(Vertices& vertices, Triangles& triangles, const RelaxationOptions& options)
      : vertices_(vertices), triangles_(triangles), options_(options) {
    for (Eigen::Index t = 0; t < triangles.rows(); ++t)
      for (int c = 0; c < 3; ++c)
        if (triangles(t, c) < 0 || triangles(t, c) >= vertices.rows())
          throw std::invalid_argument("relax_mesh: triangle " + std::to_string(t) + " indexes vertex " +
                                      std::to_string(triangles(t, c)) + " of " +
                                      std::to_string(vertices.rows()));
    cos_max_turn_ = std::cos(options.max_normal_change_degrees * 3.14159265358979323846 / 180);
    vertex_faces_.resize(static_cast<size_t>(vertices.rows()));
    for (Eigen::Index t = 0; t < triangles.rows(); ++t)
      for (int c = 0; c < 3; ++c)
        vertex_faces_[static_cast<size_t>(triangles(t, c))].push_back(static_cast<int32_t>(t));
  }

  RelaxationResult run() {
    RelaxationResult result;
    for (int iteration = 0; iteration < options_.iterations; ++iteration) {
      const size_t flips = flip_pass();
      const size_t moves = move_pass();
      result.flips += flips;
      result.moves += moves;
      if (flips == 0 && moves == 0) break;
    }
    return result;
  }

 private:
  V3 position(int32_t v) const { return vertices_.row(v).transpose(); }
  V3 normal(int32_t f) const {
    const V3 a = position(triangles_(f, 0)), b = position(triangles_(f, 1)), c = position(triangles_(f, 2));
    return (b - a).cross(c - a);
  }
  bool turned(const V3& before, const V3& after) const {
    const double l0 = before.norm(), l1 = after.norm();
    return l1 == 0 || (l0 > 0 && before.dot(after) < cos_max_turn_ * l0 * l1);
  }
  bool adjacent(int32_t a, int32_t b) const {
    for (int32_t f : vertex_faces_[static_cast<size_t>(a)])
      for (int c = 0; c < 3; ++c)
        if (triangles_(f, c) == b) return true;
    return false;
  }
  // The face other than f holding the directed edge b -> a, and its third vertex; -1 if none or
  // if the edge is not manifold.
  int32_t across(int32_t f, int32_t a, int32_t b, int32_t& opposite) const {
    int32_t found = -1;
    for (int32_t g : vertex_faces_[static_cast<size_t>(a)]) {
      if (g == f) continue;
      for (int c = 0; c < 3; ++c)
        if (triangles_(g, c) == b && triangles_(g, (c + 1) % 3) == a) {
          if (found >= 0) return -1;
          found = g;
          opposite = triangles_(g, (c + 2) % 3);
        }
    }
    return found;
  }

  // One sweep over the faces' edges in index order: flip edge ab of f = (a, b, c), g = (b, a, d)
  // into (a, d, c), (d, b, c) when it is admissible and raises the worse quality of the two.
  size_t flip_pass() {
    size_t flips = 0;
    for (int32_t f = 0; f < static_cast<int32_t>(triangles_.rows()); ++f)
      for (int e = 0; e < 3; ++e) {
        const int32_t a = triangles_(f, e), b = triangles_(f, (e + 1) % 3), c = triangles_(f, (e + 2) % 3);
        int32_t d = -1;
        const int32_t g = across(f, a, b, d);
        if (g < 0 || d == c || adjacent(c, d)) continue;
        if (vertex_faces_[static_cast<size_t>(a)].size() < 4 ||
            vertex_faces_[static_cast<size_t>(b)].size() < 4)
          continue;
        const V3 pa = position(a), pb = position(b), pc = position(c), pd = position(d);
        const double before = std::min(triangle_quality(pa, pb, pc), triangle_quality(pb, pa, pd));
        const double after = std::min(triangle_quality(pa, pd, pc), triangle_quality(pd, pb, pc));
        if (after <= before + 1e-3) continue;
        const V3 n_f = (pb - pa).cross(pc - pa), n_g = (pa - pb).cross(pd - pb);
        const V3 n1 = (pd - pa).cross(pc - pa), n2 = (pb - pd).cross(pc - pd);
        const V3 n_old = n_f + n_g;
        if (turned(n_old, n1) || turned(n_old, n2)) continue;
        const double largest = std::max({n_f.norm(), n_g.norm(), n1.norm(), n2.norm()});
        const double height = std::abs((pb - pa).cross(pc - pa).dot(pd - pa)) / largest;  // 6 V / (2 A)
        if (height > options_.max_flip_height * (pd - pc).norm()) continue;
        triangles_.row(f) << a, d, c;
        triangles_.row(g) << d, b, c;
        auto drop = [&](int32_t v, int32_t face) {
          auto& list = vertex_faces_[static_cast<size_t>(v)];
          list.erase(std::find(list.begin(), list.end(), face));
        };
        drop(a, g);
        drop(b, f);
        vertex_faces_[static_cast<size_t>(d)].push_back(f);
        vertex_faces_[static_cast<size_t>(c)].push_back(g);
        ++flips;
        break;  // f changed: its other edges are looked at again in the next pass
      }
    return flips;
  }

  // Proposes every vertex's tangential move (projected back onto the field when there is one),
  // then accepts them in index order where the guards hold against the current positions.
  size_t move_pass() {
    const Eigen::Index n = vertices_.rows();
    Vertices proposal = vertices_;
    double edge_sum = 0;
    size_t edge_count = 0;
    std::vector<int32_t> ring;
    for (Eigen::Index v = 0; v < n; ++v) {
      const auto& faces = vertex_faces_[static_cast<size_t>(v)];
      if (faces.empty()) continue;
      ring.clear();
      V3 normal_sum = V3::Zero();
      for (int32_t f : faces) {
        normal_sum += normal(f);
        for (int c = 0; c < 3; ++c)
          if (triangles_(f, c) != v) ring.push_back(triangles_(f, c));
      }
      std::sort(ring.begin(), ring.end());
      ring.erase(std::unique(ring.begin(), ring.end()), ring.end());
      V3 centroid = V3::Zero();
      for (int32_t w : ring) {
        centroid += position(w);
        edge_sum += (position(w) - position(static_cast<int32_t>(v))).norm();
        ++edge_count;
      }
      centroid /= static_cast<double>(ring.size());
      if (normal_sum.norm() == 0) continue;
      const V3 unit = normal_sum.normalized();
      V3 move = options_.step * (centroid - position(static_cast<int32_t>(v)));
      move -= move.dot(unit) * unit;
      proposal.row(v) += move.transpose();
    }
    if (options_.field && edge_count > 0)
      project(proposal, 1e-3 * edge_sum / static_cast<double>(edge_count));

    size_t moves = 0;
    for (Eigen::Index v = 0; v < n; ++v) {
      const auto& faces = vertex_faces_[static_cast<size_t>(v)];
      if (faces.empty() || proposal.row(v) == vertices_.row(v)) continue;
      const V3 old = position(static_cast<int32_t>(v)), moved = proposal.row(v).transpose();
      double worst_before = 1, worst_after = 1;
      bool ok = true;
      for (int32_t f : faces) {
        V3 before[3], after[3];
        for (int c = 0; c < 3; ++c) {
          before[c] = position(triangles_(f, c));
          after[c] = triangles_(f, c) == v ? moved : before[c];
        }
        worst_before = std::min(worst_before, triangle_quality(before[0], before[1], before[2]));
        worst_after = std::min(worst_after, triangle_quality(after[0], after[1], after[2]));
        if (turned((before[1] - before[0]).cross(before[2] - before[0]),
                   (after[1] - after[0]).cross(after[2] - after[0])))
          ok = false;
      }
      if (!ok || worst_after < worst_before || (moved - old).norm() == 0) continue;
      vertices_.row(v) = moved.transpose();
      ++moves;
    }
    return moves;
  }

  // One Newton step onto the zero set per point: p - f(p) grad f / |grad f|^2, the gradient by
  // central differences of width h; points where the gradient vanishes stay.
  void project(Vertices& points, double h) const {
    const size_t n = static_cast<size_t>(points.rows());
    std::vector<double> xyz(3 * 7 * n), values(7 * n);
    for (size_t i = 0; i < n; ++i)
      for (int s = 0; s < 7; ++s) {
        V3 p = points.row(static_cast<Eigen::Index>(i)).transpose();
        if (s > 0) p[(s - 1) / 2] += (s % 2 == 1 ? h : -h);
        for (int a = 0; a < 3; ++a) xyz[3 * (7 * i + static_cast<size_t>(s)) + static_cast<size_t>(a)] = p[a];
      }
    options_.field(xyz.data(), 7 * n, values.data());
    for (size_t i = 0; i < n; ++i) {
      const double* v = &values[7 * i];
      const V3 gradient((v[1] - v[2]) / (2 * h), (v[3] - v[4]) / (2 * h), (v[5] - v[6]) / (2 * h));
      const double g2 = gradient.squaredNorm();
      if (!(g2 > 0) || !std::isfinite(v[0])) continue;
      points.row(static_cast<Eigen::Index>(i)) -= (v[0] / g2) * gradient.transpose();
    }
  }

  Vertices& vertices_;
  Triangles& triangles_;
  const RelaxationOptions& options_;
  double cos_max_turn_ = 0;
  std::vector<std::vector<int32_t>> vertex_faces_;
};

}  // namespace

RelaxationResult relax_mesh(Vertices& vertices, Triangles& triangles, const RelaxationOptions& options) {
  return Relaxer(vertices, triangles, options).run();
}

}  // namespace ctrlavatar::geometry
