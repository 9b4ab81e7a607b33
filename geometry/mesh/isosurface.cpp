// Marching tetrahedra over a narrow band found coarse-to-fine. See isosurface.hpp.
#include "geometry/mesh/isosurface.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace ctrlavatar::geometry {
namespace {

// Node (i, j, k) of the finest grid packed as i | j << 20 | k << 40; an edge of the tetrahedral
// split as (lower node) * 8 + (the 0/1 axis offset to its upper node, 1..7).
constexpr int kAxisBits = 20;
constexpr uint64_t kAxisMask = (uint64_t{1} << kAxisBits) - 1;
constexpr uint64_t kEmpty = ~uint64_t{0};

uint64_t node_key(uint64_t i, uint64_t j, uint64_t k) {
  return i | (j << kAxisBits) | (k << (2 * kAxisBits));
}
// Corner c of a cube (bit 0 = +x, bit 1 = +y, bit 2 = +z) of edge `s` nodes.
uint64_t corner_offset(int c, uint64_t s) {
  return node_key((c & 1) * s, ((c >> 1) & 1) * s, ((c >> 2) & 1) * s);
}

// Open-addressing map from a 64-bit key to a dense index (insertion order): the band's nodes and
// edge vertices. Memory stays proportional to what was inserted.
class KeyIndex {
 public:
  explicit KeyIndex(size_t expected) { rehash(std::max<size_t>(64, expected * 2)); }
  // The index of `key`, inserting it as `next` when absent; `inserted` says which.
  uint32_t find_or_insert(uint64_t key, uint32_t next, bool& inserted) {
    if ((size_ + 1) * 2 > keys_.size()) rehash(keys_.size() * 2);
    size_t slot = position(key);
    while (keys_[slot] != kEmpty) {
      if (keys_[slot] == key) {
        inserted = false;
        return values_[slot];
      }
      slot = (slot + 1) & (keys_.size() - 1);
    }
    keys_[slot] = key;
    values_[slot] = next;
    ++size_;
    inserted = true;
    return next;
  }

 private:
  size_t position(uint64_t key) const { return static_cast<size_t>((key * 0x9E3779B97F4A7C15ull) >> shift_); }
  void rehash(size_t capacity) {
    size_t pow2 = 64;
    while (pow2 < capacity) pow2 *= 2;
    std::vector<uint64_t> old_keys(pow2, kEmpty);
    std::vector<uint32_t> old_values(pow2);
    old_keys.swap(keys_);
    old_values.swap(values_);
    shift_ = 64;
    for (size_t p = pow2; p > 1; p /= 2) --shift_;
    for (size_t s = 0; s < old_keys.size(); ++s) {
      if (old_keys[s] == kEmpty) continue;
      size_t slot = position(old_keys[s]);
      while (keys_[slot] != kEmpty) slot = (slot + 1) & (keys_.size() - 1);
      keys_[slot] = old_keys[s];
      values_[slot] = old_values[s];
    }
  }
  std::vector<uint64_t> keys_;
  std::vector<uint32_t> values_;
  size_t size_ = 0;
  int shift_ = 58;
};

// The six tetrahedra of a cube around its main diagonal 0-7, one per axis order (a, b, c):
// {0, e_a, e_a + e_b, 7}. The same split in every cube is a simplicial complex (Freudenthal/Kuhn),
// so neighbouring cubes triangulate their shared face alike. Each tetrahedron's orientation
// det(e_a, e_a + e_b, 7) is the parity of (a, b, c).
struct Tetrahedron {
  int corners[4];
  int orientation;
};
constexpr Tetrahedron kTetrahedra[6] = {
    {{0, 1, 3, 7}, +1},  // x y z
    {{0, 1, 5, 7}, -1},  // x z y
    {{0, 2, 3, 7}, -1},  // y x z
    {{0, 2, 6, 7}, +1},  // y z x
    {{0, 4, 5, 7}, +1},  // z x y
    {{0, 4, 6, 7}, -1},  // z y x
};

int permutation_parity(const int p[4]) {
  int inversions = 0;
  for (int a = 0; a < 4; ++a)
    for (int b = a + 1; b < 4; ++b) inversions += p[a] > p[b];
  return inversions % 2 == 0 ? 1 : -1;
}

// Node values and edge vertices in sparse bricks of 4 x 4 x 4 nodes, found through a small hash
// of brick keys: the lookups of neighbouring nodes stay in cache, and memory grows with the band
// (edge slots only in bricks the surface passes through).
class BrickStore {
 public:
  BrickStore() : bricks_(1 << 12) {}
  // The slot of node `key` in values(), allocating its brick (not yet evaluated: NaN) when absent.
  size_t node(uint64_t key) { return brick(key) * kNodes + local(key); }
  double& value(size_t slot) { return values_[slot]; }
  // The vertex of the edge from node `key` along offset d (1..7); -1 until created.
  int32_t& edge(uint64_t key, int d) {
    const size_t b = brick(key);
    if (edge_base_[b] < 0) {
      edge_base_[b] = static_cast<int64_t>(edges_.size());
      edges_.resize(edges_.size() + kNodes * 7, -1);
    }
    return edges_[static_cast<size_t>(edge_base_[b]) + local(key) * 7 + static_cast<size_t>(d - 1)];
  }

 private:
  static constexpr size_t kNodes = 64;
  // Each axis index shifted right by 2 (bits that would cross into the next axis's field dropped).
  static constexpr uint64_t kBrickMask =
      (kAxisMask >> 2) | ((kAxisMask >> 2) << kAxisBits) | ((kAxisMask >> 2) << (2 * kAxisBits));
  static size_t local(uint64_t key) {
    return static_cast<size_t>((key & 3) | (((key >> kAxisBits) & 3) << 2) |
                               (((key >> (2 * kAxisBits)) & 3) << 4));
  }
  size_t brick(uint64_t key) {
    const uint64_t b = (key >> 2) & kBrickMask;
    if (b == last_key_) return last_index_;
    bool inserted = false;
    const uint32_t index = bricks_.find_or_insert(b, static_cast<uint32_t>(edge_base_.size()), inserted);
    if (inserted) {
      values_.resize(values_.size() + kNodes, std::numeric_limits<double>::quiet_NaN());
      edge_base_.push_back(-1);
    }
    last_key_ = b;
    last_index_ = index;
    return index;
  }
  KeyIndex bricks_;
  std::vector<double> values_;
  std::vector<int64_t> edge_base_;
  std::vector<int32_t> edges_;
  uint64_t last_key_ = kEmpty;
  size_t last_index_ = 0;
};

class Extractor {
 public:
  Extractor(const ScalarField& field, const IsosurfaceOptions& options) : field_(field), options_(options) {
    if (!(options.cell_size > 0) || !std::isfinite(options.cell_size))
      throw std::invalid_argument("extract_isosurface: cell_size must be positive (got " +
                                  std::to_string(options.cell_size) + ")");
    if (options.coarse_levels < 0 || options.coarse_levels > 12)
      throw std::invalid_argument("extract_isosurface: coarse_levels must be in [0, 12] (got " +
                                  std::to_string(options.coarse_levels) + ")");
    if (!(options.lipschitz_bound > 0))
      throw std::invalid_argument("extract_isosurface: lipschitz_bound must be positive");
    const uint64_t coarsest = uint64_t{1} << options.coarse_levels;
    for (int a = 0; a < 3; ++a) {
      const double extent = options.upper[a] - options.lower[a];
      if (!(extent > 0) || !std::isfinite(extent))
        throw std::invalid_argument("extract_isosurface: empty box (upper must exceed lower on every axis)");
      const double cells = std::ceil(extent / options.cell_size);
      const uint64_t rounded =
          (static_cast<uint64_t>(std::max(1.0, std::min(cells, 1e7))) + coarsest - 1) / coarsest * coarsest;
      if (cells >= 1e7 || rounded + 1 > kAxisMask)
        throw std::invalid_argument(
            "extract_isosurface: the grid would have over 2^20 nodes along an axis; use larger cells");
      cells_[a] = rounded;
    }
    nudge_ = 1e-6 * options.cell_size;
  }

  IsosurfaceMesh run() {
    const int levels = options_.coarse_levels;
    uint64_t step = uint64_t{1} << levels;
    std::vector<uint64_t> cells;
    for (uint64_t k = 0; k < cells_[2]; k += step)
      for (uint64_t j = 0; j < cells_[1]; j += step)
        for (uint64_t i = 0; i < cells_[0]; i += step) cells.push_back(node_key(i, j, k));

    // Refine a cell when the surface may pass through it: its corners change sign, or every
    // corner is within lipschitz_bound x diagonal of zero (were the surface inside the cell, each
    // corner would be at most a diagonal from it).
    std::vector<uint64_t> children;
    for (int level = levels; level > 0; --level, step /= 2) {
      evaluate_corners(cells, step);
      const double threshold =
          options_.lipschitz_bound * std::sqrt(3.0) * static_cast<double>(step) * options_.cell_size;
      const uint64_t half = step / 2;
      children.clear();
      for (uint64_t cell : cells) {
        double v[8];
        corner_values(cell, step, v);
        if (!crosses(v) && max_abs(v) >= threshold) continue;
        for (int c = 0; c < 8; ++c) children.push_back(cell + corner_offset(c, half));
      }
      cells.swap(children);
    }
    evaluate_corners(cells, 1);
    children.clear();
    for (uint64_t cell : cells) {
      double v[8];
      corner_values(cell, 1, v);
      if (crosses(v)) children.push_back(cell);
    }
    // Cell order (the key sorts by z, then y, then x) makes the output independent of how the band
    // was found.
    std::sort(children.begin(), children.end());
    for (uint64_t cell : children) polygonize(cell);

    IsosurfaceMesh mesh;
    mesh.vertices =
        Eigen::Map<const Vertices>(positions_.data(), static_cast<Eigen::Index>(positions_.size() / 3), 3);
    mesh.triangles =
        Eigen::Map<const Triangles>(triangles_.data(), static_cast<Eigen::Index>(triangles_.size() / 3), 3);
    return mesh;
  }

 private:
  Eigen::Vector3d position(uint64_t key) const {
    const uint64_t index[3] = {key & kAxisMask, (key >> kAxisBits) & kAxisMask, key >> (2 * kAxisBits)};
    Eigen::Vector3d p;
    for (int a = 0; a < 3; ++a) p[a] = options_.lower[a] + static_cast<double>(index[a]) * options_.cell_size;
    return p;
  }
  bool on_boundary(uint64_t key) const {
    const uint64_t index[3] = {key & kAxisMask, (key >> kAxisBits) & kAxisMask, key >> (2 * kAxisBits)};
    for (int a = 0; a < 3; ++a)
      if (index[a] == 0 || index[a] == cells_[a]) return true;
    return false;
  }

  // Evaluates (in batches) the corners of `cells` not evaluated at a coarser level.
  void evaluate_corners(const std::vector<uint64_t>& cells, uint64_t step) {
    std::vector<uint64_t> pending;
    for (uint64_t cell : cells)
      for (int c = 0; c < 8; ++c) {
        const uint64_t key = cell + corner_offset(c, step);
        double& v = store_.value(store_.node(key));
        if (std::isnan(v)) {
          v = std::numeric_limits<double>::infinity();  // pending: listed once
          pending.push_back(key);
        }
      }
    constexpr size_t kBatch = 1 << 15;
    std::vector<double> xyz, values;
    for (size_t begin = 0; begin < pending.size(); begin += kBatch) {
      const size_t count = std::min(kBatch, pending.size() - begin);
      xyz.resize(3 * count);
      values.assign(count, std::numeric_limits<double>::quiet_NaN());
      for (size_t n = 0; n < count; ++n) {
        const Eigen::Vector3d p = position(pending[begin + n]);
        for (int a = 0; a < 3; ++a) xyz[3 * n + a] = p[a];
      }
      field_(xyz.data(), count, values.data());
      for (size_t n = 0; n < count; ++n) {
        const uint64_t key = pending[begin + n];
        double v = values[n];
        if (!std::isfinite(v))
          throw std::invalid_argument("extract_isosurface: the field returned a non-finite value at " +
                                      describe(key));
        if (v <= 0 && on_boundary(key))
          throw std::invalid_argument(
              "extract_isosurface: the field is not positive on the grid's boundary at " + describe(key) +
              " (enlarge the box)");
        if (std::abs(v) < nudge_) v = nudge_;  // no vertex on a node: see the header
        store_.value(store_.node(key)) = v;
      }
    }
  }
  std::string describe(uint64_t key) const {
    const Eigen::Vector3d p = position(key);
    return "(" + std::to_string(p.x()) + ", " + std::to_string(p.y()) + ", " + std::to_string(p.z()) + ")";
  }
  void corner_values(uint64_t cell, uint64_t step, double v[8]) {
    for (int c = 0; c < 8; ++c) v[c] = store_.value(store_.node(cell + corner_offset(c, step)));
  }
  static bool crosses(const double v[8]) {
    for (int c = 1; c < 8; ++c)
      if ((v[c] < 0) != (v[0] < 0)) return true;
    return false;
  }
  static double max_abs(const double v[8]) {
    double m = std::abs(v[0]);
    for (int c = 1; c < 8; ++c) m = std::max(m, std::abs(v[c]));
    return m;
  }

  // The vertex on the edge between cube corners a and b (one's offset a subset of the other's),
  // created once per edge and interpolated from its lower node, whichever cube asks first.
  int32_t edge_vertex(uint64_t cell, int a, int b, const double v[8]) {
    if ((a & b) != a) std::swap(a, b);
    const uint64_t lower = cell + corner_offset(a, 1);
    int32_t& index = store_.edge(lower, a ^ b);
    if (index < 0) {
      if (positions_.size() / 3 >= static_cast<size_t>(std::numeric_limits<int32_t>::max()))
        throw std::invalid_argument("extract_isosurface: over 2^31 vertices; use larger cells");
      index = static_cast<int32_t>(positions_.size() / 3);
      const double t = v[a] / (v[a] - v[b]);
      const Eigen::Vector3d pa = position(lower), pb = position(cell + corner_offset(b, 1));
      for (int axis = 0; axis < 3; ++axis) positions_.push_back(pa[axis] + t * (pb[axis] - pa[axis]));
    }
    return index;
  }
  double distance2(int32_t p, int32_t q) const {
    double d = 0;
    for (int a = 0; a < 3; ++a)
      d += (positions_[3 * p + a] - positions_[3 * q + a]) * (positions_[3 * p + a] - positions_[3 * q + a]);
    return d;
  }
  void emit(int32_t a, int32_t b, int32_t c) {
    triangles_.push_back(a);
    triangles_.push_back(b);
    triangles_.push_back(c);
  }

  void polygonize(uint64_t cell) {
    double v[8];
    corner_values(cell, 1, v);
    if (!crosses(v)) return;
    for (const Tetrahedron& tet : kTetrahedra) {
      int inside[4], outside[4], n_in = 0, n_out = 0;
      for (int q = 0; q < 4; ++q) (v[tet.corners[q]] < 0 ? inside[n_in++] : outside[n_out++]) = q;
      if (n_in == 0 || n_out == 0) continue;
      const int* c = tet.corners;
      if (n_in == 1 || n_out == 1) {
        // A lone vertex i: (i, j, k, l) ordered positively, the triangle (ij, ik, il) faces away
        // from i, which is outward when i is inside.
        const bool lone_inside = n_in == 1;
        int order[4] = {lone_inside ? inside[0] : outside[0], 0, 0, 0};
        for (int q = 0, r = 1; q < 4; ++q)
          if (q != order[0]) order[r++] = q;
        if (tet.orientation * permutation_parity(order) < 0) std::swap(order[2], order[3]);
        if (!lone_inside) std::swap(order[2], order[3]);
        emit(edge_vertex(cell, c[order[0]], c[order[1]], v), edge_vertex(cell, c[order[0]], c[order[2]], v),
             edge_vertex(cell, c[order[0]], c[order[3]], v));
      } else {
        // Two inside (i, j), two outside (k, l), ordered positively: the quad (ik, il, jl, jk) faces
        // outward; split along its shorter diagonal.
        int order[4] = {inside[0], inside[1], outside[0], outside[1]};
        if (tet.orientation * permutation_parity(order) < 0) std::swap(order[2], order[3]);
        const int i = c[order[0]], j = c[order[1]], k = c[order[2]], l = c[order[3]];
        const int32_t ik = edge_vertex(cell, i, k, v), il = edge_vertex(cell, i, l, v);
        const int32_t jl = edge_vertex(cell, j, l, v), jk = edge_vertex(cell, j, k, v);
        if (distance2(ik, jl) <= distance2(il, jk)) {
          emit(ik, il, jl);
          emit(ik, jl, jk);
        } else {
          emit(il, jl, jk);
          emit(il, jk, ik);
        }
      }
    }
  }

  const ScalarField& field_;
  const IsosurfaceOptions& options_;
  uint64_t cells_[3] = {0, 0, 0};
  double nudge_ = 0;
  BrickStore store_;
  std::vector<double> positions_;
  std::vector<int32_t> triangles_;
};

}  // namespace

IsosurfaceMesh extract_isosurface(const ScalarField& field, const IsosurfaceOptions& options) {
  return Extractor(field, options).run();
}

}  // namespace ctrlavatar::geometry
