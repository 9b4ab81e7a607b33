// Manifoldness, components and self-intersections of indexed triangle meshes. See mesh_topology.hpp.
#include "geometry/mesh/mesh_topology.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

namespace ctrlavatar::geometry {
namespace {

class UnionFind {
 public:
  explicit UnionFind(size_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), size_t{0}); }
  size_t find(size_t x) {
    while (parent_[x] != x) x = parent_[x] = parent_[parent_[x]];
    return x;
  }
  void unite(size_t a, size_t b) {
    a = find(a);
    b = find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);  // the root is the smallest index: deterministic
  }

 private:
  std::vector<size_t> parent_;
};

// One directed edge of a triangle, keyed by its undirected endpoints.
struct HalfEdge {
  int32_t lo, hi;
  bool forward;  // lo -> hi in the triangle's winding
  int32_t triangle;
  bool operator<(const HalfEdge& o) const {
    if (lo != o.lo) return lo < o.lo;
    if (hi != o.hi) return hi < o.hi;
    return triangle < o.triangle;
  }
};

void check_indices(const Triangles& triangles) {
  for (Eigen::Index t = 0; t < triangles.rows(); ++t)
    for (int c = 0; c < 3; ++c)
      if (triangles(t, c) < 0)
        throw std::invalid_argument("mesh topology: triangle " + std::to_string(t) +
                                    " has a negative vertex index");
}

std::vector<HalfEdge> sorted_half_edges(const Triangles& triangles, const std::vector<bool>* keep) {
  std::vector<HalfEdge> edges;
  edges.reserve(static_cast<size_t>(triangles.rows()) * 3);
  for (Eigen::Index t = 0; t < triangles.rows(); ++t) {
    if (keep && !(*keep)[static_cast<size_t>(t)]) continue;
    for (int c = 0; c < 3; ++c) {
      const int32_t a = triangles(t, c), b = triangles(t, (c + 1) % 3);
      edges.push_back({std::min(a, b), std::max(a, b), a < b, static_cast<int32_t>(t)});
    }
  }
  std::sort(edges.begin(), edges.end());
  return edges;
}

// Triangles sharing an edge in one union-find; returns the component of each kept triangle.
std::vector<int> components_from(const Triangles& triangles, const std::vector<HalfEdge>& edges,
                                 const std::vector<bool>* keep, int& count) {
  const size_t n = static_cast<size_t>(triangles.rows());
  UnionFind sets(n);
  for (size_t e = 1; e < edges.size(); ++e)
    if (edges[e].lo == edges[e - 1].lo && edges[e].hi == edges[e - 1].hi)
      sets.unite(static_cast<size_t>(edges[e].triangle), static_cast<size_t>(edges[e - 1].triangle));
  std::vector<int> component(n, -1), label(n, -1);
  count = 0;
  for (size_t t = 0; t < n; ++t) {
    if (keep && !(*keep)[t]) continue;
    const size_t root = sets.find(t);
    if (label[root] < 0) label[root] = count++;
    component[t] = label[root];
  }
  return component;
}

// ---- triangle-triangle intersection (Möller 1997, float64) ----

using V3 = Eigen::Vector3d;

// Whether segments pq and rs in 2D (including touching) intersect.
bool segments_intersect_2d(const Eigen::Vector2d& p, const Eigen::Vector2d& q, const Eigen::Vector2d& r,
                           const Eigen::Vector2d& s) {
  auto cross = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
    return (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
  };
  const double d1 = cross(r, s, p), d2 = cross(r, s, q), d3 = cross(p, q, r), d4 = cross(p, q, s);
  if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0))) return true;
  auto on_segment = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
    return std::min(a.x(), b.x()) <= c.x() && c.x() <= std::max(a.x(), b.x()) &&
           std::min(a.y(), b.y()) <= c.y() && c.y() <= std::max(a.y(), b.y());
  };
  return (d1 == 0 && on_segment(r, s, p)) || (d2 == 0 && on_segment(r, s, q)) ||
         (d3 == 0 && on_segment(p, q, r)) || (d4 == 0 && on_segment(p, q, s));
}

bool point_in_triangle_2d(const Eigen::Vector2d& p, const Eigen::Vector2d t[3]) {
  double sign = 0;
  for (int e = 0; e < 3; ++e) {
    const Eigen::Vector2d& a = t[e];
    const Eigen::Vector2d& b = t[(e + 1) % 3];
    const double c = (b.x() - a.x()) * (p.y() - a.y()) - (b.y() - a.y()) * (p.x() - a.x());
    if (c == 0) continue;
    if (sign == 0)
      sign = c;
    else if ((c > 0) != (sign > 0))
      return false;
  }
  return true;
}

bool coplanar_intersect(const V3 a[3], const V3 b[3], const V3& normal) {
  // Project onto the plane of the dominant normal axis.
  int drop = 0;
  if (std::abs(normal[1]) > std::abs(normal[drop])) drop = 1;
  if (std::abs(normal[2]) > std::abs(normal[drop])) drop = 2;
  const int u = (drop + 1) % 3, w = (drop + 2) % 3;
  Eigen::Vector2d pa[3], pb[3];
  for (int i = 0; i < 3; ++i) {
    pa[i] = {a[i][u], a[i][w]};
    pb[i] = {b[i][u], b[i][w]};
  }
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (segments_intersect_2d(pa[i], pa[(i + 1) % 3], pb[j], pb[(j + 1) % 3])) return true;
  return point_in_triangle_2d(pa[0], pb) || point_in_triangle_2d(pb[0], pa);
}

// The interval where triangle (with signed plane distances d) meets the line of projections p.
bool interval(const double p[3], const double d[3], double& t0, double& t1) {
  // Find the vertex alone on its side.
  int lone;
  if ((d[0] > 0) == (d[1] > 0) && d[0] != 0 && d[1] != 0)
    lone = 2;
  else if ((d[0] > 0) == (d[2] > 0) && d[0] != 0 && d[2] != 0)
    lone = 1;
  else if ((d[1] > 0) == (d[2] > 0) && d[1] != 0 && d[2] != 0)
    lone = 0;
  else if (d[0] != 0)
    lone = 0;
  else if (d[1] != 0)
    lone = 1;
  else if (d[2] != 0)
    lone = 2;
  else
    return false;  // coplanar
  const int a = (lone + 1) % 3, b = (lone + 2) % 3;
  t0 = p[a] + (p[lone] - p[a]) * d[a] / (d[a] - d[lone]);
  t1 = p[b] + (p[lone] - p[b]) * d[b] / (d[b] - d[lone]);
  if (d[a] == d[lone]) t0 = p[a];
  if (d[b] == d[lone]) t1 = p[b];
  if (t0 > t1) std::swap(t0, t1);
  return true;
}

bool triangles_intersect(const V3 a[3], const V3 b[3]) {
  const V3 na = (a[1] - a[0]).cross(a[2] - a[0]);
  const V3 nb = (b[1] - b[0]).cross(b[2] - b[0]);
  // Distances of b's vertices to a's plane and back. Distances below 1e-10 of the triangles' size
  // are rounding (a generated surface has many exactly coplanar neighbours, e.g. a cylinder's
  // strips): they count as zero, so nearly coplanar pairs take the well-conditioned 2D test
  // instead of an intersection line of noise.
  double db[3], da[3];
  const double scale_a = na.norm(), scale_b = nb.norm();
  if (scale_a == 0 || scale_b == 0) return false;  // degenerate triangles do not cross anything
  double size = 0;
  for (int i = 0; i < 3; ++i)
    size = std::max({size, (a[i] - a[(i + 1) % 3]).norm(), (b[i] - b[(i + 1) % 3]).norm()});
  const double eps = 1e-10 * size;
  for (int i = 0; i < 3; ++i) {
    db[i] = na.dot(b[i] - a[0]) / scale_a;
    da[i] = nb.dot(a[i] - b[0]) / scale_b;
    if (std::abs(db[i]) < eps) db[i] = 0;
    if (std::abs(da[i]) < eps) da[i] = 0;
  }
  if ((db[0] > 0 && db[1] > 0 && db[2] > 0) || (db[0] < 0 && db[1] < 0 && db[2] < 0)) return false;
  if ((da[0] > 0 && da[1] > 0 && da[2] > 0) || (da[0] < 0 && da[1] < 0 && da[2] < 0)) return false;
  if (db[0] == 0 && db[1] == 0 && db[2] == 0) return coplanar_intersect(a, b, na);
  const V3 direction = na.cross(nb);
  int axis = 0;
  if (std::abs(direction[1]) > std::abs(direction[axis])) axis = 1;
  if (std::abs(direction[2]) > std::abs(direction[axis])) axis = 2;
  const double pa[3] = {a[0][axis], a[1][axis], a[2][axis]};
  const double pb[3] = {b[0][axis], b[1][axis], b[2][axis]};
  double a0, a1, b0, b1;
  if (!interval(pa, da, a0, a1) || !interval(pb, db, b0, b1)) return coplanar_intersect(a, b, na);
  return a1 >= b0 && b1 >= a0;
}

}  // namespace

MeshTopology mesh_topology(const Triangles& triangles) {
  check_indices(triangles);
  MeshTopology topology;
  topology.triangles = static_cast<size_t>(triangles.rows());
  const std::vector<HalfEdge> edges = sorted_half_edges(triangles, nullptr);
  for (size_t begin = 0; begin < edges.size();) {
    size_t end = begin + 1;
    size_t forward = edges[begin].forward;
    while (end < edges.size() && edges[end].lo == edges[begin].lo && edges[end].hi == edges[begin].hi)
      forward += edges[end++].forward;
    const size_t uses = end - begin;
    ++topology.edges;
    if (uses == 1)
      ++topology.boundary_edges;
    else if (uses > 2 || forward != 1)
      ++topology.non_manifold_edges;
    begin = end;
  }
  int count = 0;
  components_from(triangles, edges, nullptr, count);
  topology.components = static_cast<size_t>(count);

  // Fan check: the triangles around a vertex, joined through the edges they share at it, must be
  // one group.
  int32_t max_vertex = -1;
  for (Eigen::Index t = 0; t < triangles.rows(); ++t)
    max_vertex = std::max({max_vertex, triangles(t, 0), triangles(t, 1), triangles(t, 2)});
  const size_t n_vertices = static_cast<size_t>(max_vertex + 1);
  std::vector<size_t> start(n_vertices + 1, 0);
  for (Eigen::Index t = 0; t < triangles.rows(); ++t)
    for (int c = 0; c < 3; ++c) ++start[static_cast<size_t>(triangles(t, c)) + 1];
  for (size_t v = 0; v < n_vertices; ++v) start[v + 1] += start[v];
  std::vector<int32_t> incident(start.back());
  std::vector<size_t> fill(start.begin(), start.end() - 1);
  for (Eigen::Index t = 0; t < triangles.rows(); ++t)
    for (int c = 0; c < 3; ++c)
      incident[fill[static_cast<size_t>(triangles(t, c))]++] = static_cast<int32_t>(t);
  std::vector<std::pair<int32_t, size_t>> neighbours;  // (other vertex, local triangle)
  for (size_t v = 0; v < n_vertices; ++v) {
    const size_t n = start[v + 1] - start[v];
    if (n == 0) continue;
    ++topology.vertices;
    neighbours.clear();
    for (size_t i = 0; i < n; ++i) {
      const int32_t t = incident[start[v] + i];
      for (int c = 0; c < 3; ++c)
        if (triangles(t, c) != static_cast<int32_t>(v)) neighbours.push_back({triangles(t, c), i});
    }
    std::sort(neighbours.begin(), neighbours.end());
    UnionFind fan(n);
    for (size_t e = 1; e < neighbours.size(); ++e)
      if (neighbours[e].first == neighbours[e - 1].first)
        fan.unite(neighbours[e].second, neighbours[e - 1].second);
    size_t groups = 0;
    for (size_t i = 0; i < n; ++i) groups += fan.find(i) == i;
    if (groups > 1) ++topology.non_manifold_vertices;
  }
  return topology;
}

std::vector<int> triangle_components(const Triangles& triangles, const std::vector<bool>& keep, int& count) {
  check_indices(triangles);
  if (keep.size() != static_cast<size_t>(triangles.rows()))
    throw std::invalid_argument("triangle_components: keep has " + std::to_string(keep.size()) +
                                " entries for " + std::to_string(triangles.rows()) + " triangles");
  return components_from(triangles, sorted_half_edges(triangles, &keep), &keep, count);
}

size_t count_self_intersections(const Vertices& vertices, const Triangles& triangles, size_t max_pairs) {
  check_indices(triangles);
  const size_t n = static_cast<size_t>(triangles.rows());
  if (n < 2) return 0;
  for (Eigen::Index t = 0; t < triangles.rows(); ++t)
    for (int c = 0; c < 3; ++c)
      if (triangles(t, c) >= vertices.rows())
        throw std::invalid_argument("count_self_intersections: triangle " + std::to_string(t) +
                                    " indexes past the vertices");
  std::vector<V3> lo(n), hi(n);
  V3 all_lo = V3::Constant(std::numeric_limits<double>::infinity()), all_hi = -all_lo;
  double mean_extent = 0;
  for (size_t t = 0; t < n; ++t) {
    lo[t] = hi[t] = vertices.row(triangles(static_cast<Eigen::Index>(t), 0)).transpose();
    for (int c = 1; c < 3; ++c) {
      const V3 p = vertices.row(triangles(static_cast<Eigen::Index>(t), c)).transpose();
      lo[t] = lo[t].cwiseMin(p);
      hi[t] = hi[t].cwiseMax(p);
    }
    all_lo = all_lo.cwiseMin(lo[t]);
    all_hi = all_hi.cwiseMax(hi[t]);
    mean_extent += (hi[t] - lo[t]).maxCoeff();
  }
  mean_extent /= static_cast<double>(n);
  // Broad phase: a uniform grid of about the mean triangle size, capped so that it has at most
  // ~8 cells per triangle.
  const V3 span = (all_hi - all_lo).cwiseMax(1e-12);
  double cell = std::max(mean_extent, 1e-12);
  while ((span / cell).array().ceil().prod() > 8.0 * static_cast<double>(n) + 64) cell *= 1.5;
  std::array<long, 3> dims;
  for (int a = 0; a < 3; ++a) dims[a] = std::max(1L, static_cast<long>(std::ceil(span[a] / cell)));
  auto cell_of = [&](const V3& p, int a) {
    return std::clamp(static_cast<long>((p[a] - all_lo[a]) / cell), 0L, dims[a] - 1);
  };
  std::vector<std::pair<long, int32_t>> entries;  // (cell, triangle)
  for (size_t t = 0; t < n; ++t) {
    long l[3], h[3];
    for (int a = 0; a < 3; ++a) {
      l[a] = cell_of(lo[t], a);
      h[a] = cell_of(hi[t], a);
    }
    for (long z = l[2]; z <= h[2]; ++z)
      for (long y = l[1]; y <= h[1]; ++y)
        for (long x = l[0]; x <= h[0]; ++x)
          entries.push_back({(z * dims[1] + y) * dims[0] + x, static_cast<int32_t>(t)});
  }
  std::sort(entries.begin(), entries.end());
  size_t found = 0;
  V3 pa[3], pb[3];
  for (size_t begin = 0; begin < entries.size() && found < max_pairs;) {
    size_t end = begin;
    while (end < entries.size() && entries[end].first == entries[begin].first) ++end;
    const long id = entries[begin].first;
    const long cx = id % dims[0], cy = (id / dims[0]) % dims[1], cz = id / (dims[0] * dims[1]);
    for (size_t i = begin; i < end && found < max_pairs; ++i)
      for (size_t j = i + 1; j < end && found < max_pairs; ++j) {
        const int32_t s = entries[i].second, t = entries[j].second;
        bool overlap = true;
        for (int a = 0; a < 3; ++a) overlap = overlap && lo[s][a] <= hi[t][a] && lo[t][a] <= hi[s][a];
        if (!overlap) continue;
        // Test each pair once: in the cell holding the lower corner of the boxes' overlap.
        const V3 corner = lo[s].cwiseMax(lo[t]);
        if (cell_of(corner, 0) != cx || cell_of(corner, 1) != cy || cell_of(corner, 2) != cz) continue;
        bool shares = false;
        for (int a = 0; a < 3; ++a)
          for (int b = 0; b < 3; ++b) shares = shares || triangles(s, a) == triangles(t, b);
        if (shares) continue;
        for (int c = 0; c < 3; ++c) {
          pa[c] = vertices.row(triangles(s, c)).transpose();
          pb[c] = vertices.row(triangles(t, c)).transpose();
        }
        if (triangles_intersect(pa, pb)) ++found;
      }
    begin = end;
  }
  return found;
}

}  // namespace ctrlavatar::geometry
