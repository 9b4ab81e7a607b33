#include "geometry/mesh/face_lattice.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <unordered_map>

namespace ctrlavatar::geometry {

FaceLattice face_lattice(const Triangles& triangles, size_t vertex_count, int order) {
  if (order < 1 || order > 64)
    throw std::invalid_argument("face lattice: order " + std::to_string(order) + " is not in [1, 64]");
  const size_t nf = static_cast<size_t>(triangles.rows());
  const int N = order;
  for (size_t f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      const int v = triangles(static_cast<Eigen::Index>(f), k);
      if (v < 0 || static_cast<size_t>(v) >= vertex_count)
        throw std::invalid_argument("face lattice: face " + std::to_string(f) + " names vertex " +
                                    std::to_string(v) + " of " + std::to_string(vertex_count));
    }
  // Edges ≤ 3F/2 on a closed mesh, 3F at most.
  const double most = static_cast<double>(vertex_count) + static_cast<double>(nf) * 3.0 * (N - 1) +
                      static_cast<double>(nf) * (N - 1) * (N - 2) / 2.0;
  if (most >= static_cast<double>(std::numeric_limits<uint32_t>::max()))
    throw std::invalid_argument("face lattice: " + std::to_string(nf) + " faces at order " +
                                std::to_string(N) + " have too many points");
  FaceLattice l;
  l.order = N;
  l.vertex_count = vertex_count;
  l.per_face = static_cast<size_t>((N + 1) * (N + 2) / 2);
  l.node_point.assign(nf * l.per_face, 0);
  l.points = vertex_count;
  auto add_point = [&](size_t face, double b0, double b1, double b2) {
    l.point_face.push_back(static_cast<uint32_t>(face));
    l.point_barycentric.insert(l.point_barycentric.end(), {b0, b1, b2});
    return static_cast<uint32_t>(l.points++);
  };
  // The first of an edge's N − 1 interior points (numbered from its lower vertex's end).
  std::unordered_map<uint64_t, uint32_t> edge_first;
  if (N > 1) edge_first.reserve(2 * nf);
  const int corner_ij[3][2] = {{0, 0}, {N, 0}, {0, N}};
  for (size_t f = 0; f < nf; ++f) {
    int c[3];
    for (int k = 0; k < 3; ++k) c[k] = triangles(static_cast<Eigen::Index>(f), k);
    uint32_t* nodes = &l.node_point[f * l.per_face];
    for (int k = 0; k < 3; ++k)
      nodes[FaceLattice::node(N, corner_ij[k][0], corner_ij[k][1])] = static_cast<uint32_t>(c[k]);
    for (int a = 0; a < 3 && N > 1; ++a) {
      const int b = (a + 1) % 3;
      const bool a_is_lo = c[a] < c[b];
      const int k_lo = a_is_lo ? a : b, k_hi = a_is_lo ? b : a;
      const uint64_t key = (static_cast<uint64_t>(c[k_lo]) << 32) | static_cast<uint32_t>(c[k_hi]);
      auto [it, fresh] = edge_first.try_emplace(key, static_cast<uint32_t>(l.points));
      if (fresh)
        for (int s = 1; s < N; ++s) {
          double bb[3] = {0, 0, 0};
          bb[k_hi] = static_cast<double>(s) / N;
          bb[k_lo] = 1.0 - bb[k_hi];
          add_point(f, bb[0], bb[1], bb[2]);
        }
      // Node t steps from corner a towards corner b.
      for (int t = 1; t < N; ++t) {
        const int i = corner_ij[a][0] + t * (corner_ij[b][0] - corner_ij[a][0]) / N;
        const int j = corner_ij[a][1] + t * (corner_ij[b][1] - corner_ij[a][1]) / N;
        nodes[FaceLattice::node(N, i, j)] = it->second + static_cast<uint32_t>((a_is_lo ? t : N - t) - 1);
      }
    }
    for (int i = 1; i < N; ++i)
      for (int j = 1; i + j < N; ++j)
        nodes[FaceLattice::node(N, i, j)] = add_point(f, 1.0 - static_cast<double>(i + j) / N,
                                                      static_cast<double>(i) / N, static_cast<double>(j) / N);
  }
  return l;
}

Eigen::Vector3d FaceLattice::interpolate(const std::vector<float>& values, size_t face,
                                         const Eigen::Vector3d& b) const {
  const int N = order;
  const double s1 = std::clamp(b[1], 0.0, 1.0) * N, s2 = std::clamp(b[2], 0.0, 1.0) * N;
  const int i = std::clamp(static_cast<int>(std::floor(s1)), 0, N - 1);
  const int j = std::clamp(static_cast<int>(std::floor(s2)), 0, N - 1 - i);
  const double u = s1 - i, v = s2 - j;
  const uint32_t* nodes = &node_point[face * per_face];
  size_t p[3];
  double w[3];
  if (u + v > 1.0 && i + j + 1 <= N - 1) {
    p[0] = nodes[node(N, i + 1, j)];
    p[1] = nodes[node(N, i, j + 1)];
    p[2] = nodes[node(N, i + 1, j + 1)];
    w[0] = 1.0 - v;
    w[1] = 1.0 - u;
    w[2] = u + v - 1.0;
  } else {
    p[0] = nodes[node(N, i, j)];
    p[1] = nodes[node(N, i + 1, j)];
    p[2] = nodes[node(N, i, j + 1)];
    w[0] = 1.0 - u - v;
    w[1] = u;
    w[2] = v;
  }
  Eigen::Vector3d out = Eigen::Vector3d::Zero();
  for (int k = 0; k < 3; ++k)
    for (int c = 0; c < 3; ++c) out[c] += w[k] * values[3 * p[k] + static_cast<size_t>(c)];
  return out;
}

Vertices lattice_positions(const FaceLattice& l, const Vertices& vertices, const Triangles& triangles) {
  if (static_cast<size_t>(vertices.rows()) != l.vertex_count)
    throw std::invalid_argument("face lattice: built for " + std::to_string(l.vertex_count) +
                                " vertices, given " + std::to_string(vertices.rows()));
  Vertices x(static_cast<Eigen::Index>(l.points), 3);
  x.topRows(vertices.rows()) = vertices;
  for (size_t p = l.vertex_count; p < l.points; ++p) {
    const size_t q = p - l.vertex_count;
    const auto f = static_cast<Eigen::Index>(l.point_face[q]);
    const double* b = &l.point_barycentric[3 * q];
    x.row(static_cast<Eigen::Index>(p)) = b[0] * vertices.row(triangles(f, 0)) +
                                          b[1] * vertices.row(triangles(f, 1)) +
                                          b[2] * vertices.row(triangles(f, 2));
  }
  return x;
}

}  // namespace ctrlavatar::geometry
