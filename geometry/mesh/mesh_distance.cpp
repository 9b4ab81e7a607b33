#include "geometry/mesh/mesh_distance.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <stdexcept>
#include <string>
#include <unordered_map>

#include "host/ocl/kernel.hpp"

namespace ctrlavatar::geometry {

Eigen::Vector3d closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                          const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + d1 / (d1 - d3) * ab;
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + d2 / (d2 - d6) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b);
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

double point_triangle_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                               const Eigen::Vector3d& c) {
  return (p - closest_point_on_triangle(p, a, b, c)).norm();
}

std::vector<double> distance_to_mesh(const Vertices& points, const Vertices& mv, const Triangles& mt,
                                     double cap) {
  std::vector<double> out(static_cast<size_t>(points.rows()), cap);
  if (points.rows() == 0 || mt.rows() == 0) return out;
  // Cells about the size of a face; a point searches shells of cells outwards and stops once the
  // best distance found is no more than the shell's inner distance (or the cap is reached).
  double edge = 0;
  for (Eigen::Index f = 0; f < mt.rows(); ++f) edge += (mv.row(mt(f, 0)) - mv.row(mt(f, 1))).norm();
  const double h = std::max(std::min(cap, 2.0 * edge / static_cast<double>(mt.rows())), cap / 64);
  auto cell = [&](double x) { return static_cast<int64_t>(std::floor(x / h)); };
  auto key = [](int64_t x, int64_t y, int64_t z) {
    return (static_cast<uint64_t>(x + (1 << 20)) << 42) | (static_cast<uint64_t>(y + (1 << 20)) << 21) |
           static_cast<uint64_t>(z + (1 << 20));
  };
  const Eigen::Vector3d plo = points.colwise().minCoeff().transpose().array() - cap,
                        phi = points.colwise().maxCoeff().transpose().array() + cap;
  std::unordered_map<uint64_t, std::vector<int>> grid;
  for (Eigen::Index f = 0; f < mt.rows(); ++f) {
    Eigen::Vector3d lo = mv.row(mt(f, 0)).transpose(), hi = lo;
    for (int k = 1; k < 3; ++k)
      lo = lo.cwiseMin(mv.row(mt(f, k)).transpose()), hi = hi.cwiseMax(mv.row(mt(f, k)).transpose());
    if ((hi.array() < plo.array()).any() || (lo.array() > phi.array()).any()) continue;
    for (int64_t x = cell(lo.x()); x <= cell(hi.x()); ++x)
      for (int64_t y = cell(lo.y()); y <= cell(hi.y()); ++y)
        for (int64_t z = cell(lo.z()); z <= cell(hi.z()); ++z)
          grid[key(x, y, z)].push_back(static_cast<int>(f));
  }
  const auto max_ring = static_cast<int64_t>(std::ceil(cap / h)) + 1;
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const Eigen::Vector3d p = points.row(i).transpose();
    double best = cap;
    const int64_t cx = cell(p.x()), cy = cell(p.y()), cz = cell(p.z());
    for (int64_t r = 0; r <= max_ring; ++r) {
      for (int64_t x = cx - r; x <= cx + r; ++x)
        for (int64_t y = cy - r; y <= cy + r; ++y)
          for (int64_t z = cz - r; z <= cz + r; ++z) {
            if (std::max({std::abs(x - cx), std::abs(y - cy), std::abs(z - cz)}) != r)
              continue;  // the shell only
            const auto it = grid.find(key(x, y, z));
            if (it == grid.end()) continue;
            for (int f : it->second)
              best = std::min(
                  best, point_triangle_distance(p, mv.row(mt(f, 0)).transpose(), mv.row(mt(f, 1)).transpose(),
                                                mv.row(mt(f, 2)).transpose()));
          }
      if (best <= static_cast<double>(r) * h) break;  // every unvisited cell is at least r·h away
    }
    out[static_cast<size_t>(i)] = best;
  }
  return out;
}

// ---- the tree ----

namespace {

// Squared distance from p to the box [lo, hi] (0 inside).
double box_distance2(const Eigen::Vector3d& p, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  const Eigen::Vector3d d = (lo - p).cwiseMax(p - hi).cwiseMax(0.0);
  return d.squaredNorm();
}

// The kernel's traversal stack; the host refuses trees deeper than it can hold.
constexpr int kDeviceStack = 64;

}  // namespace

TriangleTree::TriangleTree(const Vertices& vertices, const Triangles& triangles, int leaf_size)
    : vertices_(vertices), triangles_(triangles), leaf_size_(std::max(leaf_size, 1)) {
  if (triangles_.rows() == 0) throw std::invalid_argument("triangle tree: the mesh has no triangles");
  for (Eigen::Index f = 0; f < triangles_.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (triangles_(f, k) < 0 || triangles_(f, k) >= vertices_.rows())
        throw std::invalid_argument("triangle tree: face " + std::to_string(f) + " uses vertex " +
                                    std::to_string(triangles_(f, k)) + " of " +
                                    std::to_string(vertices_.rows()));
  std::vector<Eigen::Vector3d> centroid(static_cast<size_t>(triangles_.rows()));
  for (Eigen::Index f = 0; f < triangles_.rows(); ++f)
    centroid[static_cast<size_t>(f)] =
        (vertices_.row(triangles_(f, 0)) + vertices_.row(triangles_(f, 1)) + vertices_.row(triangles_(f, 2)))
            .transpose() /
        3.0;
  order_.resize(centroid.size());
  std::iota(order_.begin(), order_.end(), 0);
  nodes_.reserve(4 * centroid.size() / static_cast<size_t>(leaf_size_) + 2);
  build(0, static_cast<int>(triangles_.rows()), 1, centroid);
  // Median splits keep the depth at ⌈log2(F / leaf)⌉ + 1, far below the stack; checked all the same.
  if (depth_ + 2 > kDeviceStack)
    throw std::invalid_argument("triangle tree: depth " + std::to_string(depth_) +
                                " exceeds the search stack");
}

int TriangleTree::build(int first, int count, int depth, const std::vector<Eigen::Vector3d>& centroid) {
  depth_ = std::max(depth_, depth);
  const int id = static_cast<int>(nodes_.size());
  nodes_.emplace_back();
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = -lo, clo = lo, chi = hi;
  for (int k = first; k < first + count; ++k) {
    const int f = order_[static_cast<size_t>(k)];
    for (int c = 0; c < 3; ++c) {
      lo = lo.cwiseMin(vertices_.row(triangles_(f, c)).transpose());
      hi = hi.cwiseMax(vertices_.row(triangles_(f, c)).transpose());
    }
    clo = clo.cwiseMin(centroid[static_cast<size_t>(f)]);
    chi = chi.cwiseMax(centroid[static_cast<size_t>(f)]);
  }
  int left = -1, right = -1;
  if (count > leaf_size_) {
    int axis = 0;
    (chi - clo).maxCoeff(&axis);
    const int mid = first + count / 2;
    // Ties by index, so the tree (and so which of two equidistant triangles wins) is deterministic.
    std::nth_element(order_.begin() + first, order_.begin() + mid, order_.begin() + first + count,
                     [&](int a, int b) {
                       const double ca = centroid[static_cast<size_t>(a)][axis],
                                    cb = centroid[static_cast<size_t>(b)][axis];
                       return ca < cb || (ca == cb && a < b);
                     });
    left = build(first, mid - first, depth + 1, centroid);
    right = build(mid, first + count - mid, depth + 1, centroid);
  }
  Node& n = nodes_[static_cast<size_t>(id)];
  n.lo = lo;
  n.hi = hi;
  n.left = left;
  n.right = right;
  n.first = first;
  n.count = count;
  return id;
}

double TriangleTree::closest(const Eigen::Vector3d& p, int& triangle, Eigen::Vector3d& point) const {
  double best = INFINITY;  // squared
  triangle = -1;
  int stack[kDeviceStack];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = nodes_[static_cast<size_t>(stack[--top])];
    if (box_distance2(p, n.lo, n.hi) >= best) continue;
    if (n.left < 0) {
      for (int k = n.first; k < n.first + n.count; ++k) {
        const int f = order_[static_cast<size_t>(k)];
        const Eigen::Vector3d c = closest_point_on_triangle(p, vertices_.row(triangles_(f, 0)).transpose(),
                                                            vertices_.row(triangles_(f, 1)).transpose(),
                                                            vertices_.row(triangles_(f, 2)).transpose());
        const double d2 = (p - c).squaredNorm();
        if (d2 < best) {
          best = d2;
          triangle = f;
          point = c;
        }
      }
      continue;
    }
    // The nearer child is pushed last, so it is searched first and prunes the other.
    const Node& l = nodes_[static_cast<size_t>(n.left)];
    const Node& r = nodes_[static_cast<size_t>(n.right)];
    const double dl = box_distance2(p, l.lo, l.hi), dr = box_distance2(p, r.lo, r.hi);
    if (dl <= dr) {
      stack[top++] = n.right;
      stack[top++] = n.left;
    } else {
      stack[top++] = n.left;
      stack[top++] = n.right;
    }
  }
  return std::sqrt(best);
}

ClosestHits TriangleTree::closest(const Vertices& points) const {
  ClosestHits h;
  const auto n = static_cast<size_t>(points.rows());
  h.distance.resize(n);
  h.triangle.resize(n);
  h.point.resize(points.rows(), 3);
  for (size_t i = 0; i < n; ++i) {
    Eigen::Vector3d c;
    h.distance[i] = closest(points.row(static_cast<Eigen::Index>(i)).transpose(), h.triangle[i], c);
    h.point.row(static_cast<Eigen::Index>(i)) = c.transpose();
  }
  return h;
}

// ---- the device tree ----

DeviceTriangleTree::DeviceTriangleTree(ocl::Context& ctx, const TriangleTree& tree)
    : ctx_(ctx), program_(ctx.program("mesh_distance.cl")) {
  const auto nv = static_cast<size_t>(tree.vertices_.rows());
  std::vector<float> v(3 * nv);
  for (size_t i = 0; i < nv; ++i)
    for (int k = 0; k < 3; ++k)
      v[3 * i + static_cast<size_t>(k)] = static_cast<float>(tree.vertices_(static_cast<Eigen::Index>(i), k));
  const size_t nt = tree.order_.size(), nn = tree.nodes_.size();
  std::vector<std::uint32_t> tri(3 * nt);
  for (size_t k = 0; k < nt; ++k)
    for (int c = 0; c < 3; ++c)
      tri[3 * k + static_cast<size_t>(c)] = static_cast<std::uint32_t>(tree.triangles_(tree.order_[k], c));
  // Boxes of the float positions (min and max are exact in float), so they bound what the kernel tests.
  std::vector<float> nf(8 * nn);
  std::vector<int> ni(4 * nn);
  for (size_t k = 0; k < nn; ++k) {
    const auto& n = tree.nodes_[k];
    float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (int t = n.first; t < n.first + n.count; ++t)
      for (int c = 0; c < 3; ++c)
        for (int a = 0; a < 3; ++a) {
          const float x =
              v[3 * tri[3 * static_cast<size_t>(t) + static_cast<size_t>(c)] + static_cast<size_t>(a)];
          lo[a] = std::min(lo[a], x);
          hi[a] = std::max(hi[a], x);
        }
    for (int a = 0; a < 3; ++a) {
      nf[8 * k + static_cast<size_t>(a)] = lo[a];
      nf[8 * k + 4 + static_cast<size_t>(a)] = hi[a];
    }
    ni[4 * k] = n.left;
    ni[4 * k + 1] = n.right;
    ni[4 * k + 2] = n.first;
    ni[4 * k + 3] = n.count;
  }
  vertices_ = ocl::Buffer<float>(ctx, v, "mesh-distance vertices");
  tri_ = ocl::Buffer<std::uint32_t>(ctx, tri, "mesh-distance triangles");
  node_f_ = ocl::Buffer<float>(ctx, nf, "mesh-distance tree boxes");
  node_i_ = ocl::Buffer<int>(ctx, ni, "mesh-distance tree nodes");
  order_ = ocl::Buffer<int>(ctx, tree.order_, "mesh-distance triangle order");
}

ClosestHits DeviceTriangleTree::closest(const Vertices& points, size_t max_chunk) {
  const auto n = static_cast<size_t>(points.rows());
  ClosestHits h;
  h.distance.resize(n);
  h.triangle.resize(n);
  h.point.resize(points.rows(), 3);
  if (n == 0) return h;
  // Per query: 3 floats in, 1 distance, 1 triangle, 3 floats out (32 bytes); a chunk uses at most a
  // quarter of the device's memory and no buffer larger than its largest allocation.
  const auto& dev = ctx_.device();
  const size_t by_alloc = static_cast<size_t>(dev.max_alloc_bytes) / (3 * sizeof(float));
  const size_t by_total = static_cast<size_t>(dev.global_mem_bytes) / 4 / 32;
  size_t chunk = std::max<size_t>(64, std::min({n, by_alloc, by_total}));
  if (max_chunk > 0) chunk = std::min(chunk, max_chunk);
  ocl::Buffer<float> q(ctx_, 3 * chunk, "mesh-distance queries"), d(ctx_, chunk, "mesh-distances"),
      cp(ctx_, 3 * chunk, "closest points");
  ocl::Buffer<int> t(ctx_, chunk, "closest triangles");
  // Poisoned, so a query the kernel skipped shows as NaN / -1 rather than as stale memory.
  d.upload(ctx_.queue(), std::vector<float>(chunk, NAN));
  cp.upload(ctx_.queue(), std::vector<float>(3 * chunk, NAN));
  t.upload(ctx_.queue(), std::vector<int>(chunk, -1));
  ocl::Kernel k(program_, "mesh_closest_point");
  std::vector<float> qf(3 * chunk), df, pf;
  std::vector<int> tf;
  for (size_t start = 0; start < n; start += chunk) {
    const size_t m = std::min(chunk, n - start);
    for (size_t i = 0; i < m; ++i)
      for (int a = 0; a < 3; ++a)
        qf[3 * i + static_cast<size_t>(a)] =
            static_cast<float>(points(static_cast<Eigen::Index>(start + i), a));
    q.upload(ctx_.queue(), qf.data(), 3 * m);
    k.set_args(q, vertices_, tri_, node_f_, node_i_, order_, cl_uint(m), d, t, cp);
    k.launch1d(ctx_.queue(), m, 64);
    df.resize(m);
    tf.resize(m);
    pf.resize(3 * m);
    d.download(ctx_.queue(), df.data(), m);
    t.download(ctx_.queue(), tf.data(), m);
    cp.download(ctx_.queue(), pf.data(), 3 * m);
    for (size_t i = 0; i < m; ++i) {
      h.distance[start + i] = df[i];
      h.triangle[start + i] = tf[i];
      for (int a = 0; a < 3; ++a)
        h.point(static_cast<Eigen::Index>(start + i), a) = pf[3 * i + static_cast<size_t>(a)];
    }
  }
  return h;
}

}  // namespace ctrlavatar::geometry
