// Garland–Heckbert quadric edge collapse with topology and shape guards. See mesh_decimation.hpp.
#include "geometry/mesh/mesh_decimation.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>
#include <iterator>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

namespace ctrlavatar::geometry {
namespace {

using V3 = Eigen::Vector3d;

struct Candidate {
  double cost;
  int32_t lo, hi;
  uint32_t stamp_lo,
      stamp_hi;  // the position is recomputed when popped: a small entry keeps the heap in cache
};
// The cheapest first; equal costs by (lo, hi), so the order never depends on the heap's history.
struct Costlier {
  bool operator()(const Candidate& a, const Candidate& b) const {
    return std::tie(a.cost, a.lo, a.hi) > std::tie(b.cost, b.lo, b.hi);
  }
};

// A refused candidate and how often its endpoints' fans had changed when it was refused.
struct Refused {
  Candidate candidate;
  uint32_t touched_lo, touched_hi;
};

class Decimator {
 public:
  Decimator(Vertices& vertices, Triangles& triangles, const DecimationOptions& options)
      : vertices_(vertices), triangles_(triangles), options_(options) {
    const Eigen::Index n = vertices.rows();
    for (Eigen::Index t = 0; t < triangles.rows(); ++t)
      for (int c = 0; c < 3; ++c)
        if (triangles(t, c) < 0 || triangles(t, c) >= n)
          throw std::invalid_argument("decimate: triangle " + std::to_string(t) + " indexes vertex " +
                                      std::to_string(triangles(t, c)) + " of " + std::to_string(n));
    if (options.target_vertices < 4)
      throw std::invalid_argument("decimate: target_vertices must be at least 4");
    cos_max_turn_ = std::cos(options.max_normal_change_degrees * 3.14159265358979323846 / 180);
    faces_.resize(static_cast<size_t>(triangles.rows()));
    face_alive_.assign(faces_.size(), true);
    vertex_faces_.resize(static_cast<size_t>(n));
    quadrics_.assign(static_cast<size_t>(n), Eigen::Matrix4d::Zero());
    stamps_.assign(static_cast<size_t>(n), 0);
    touched_.assign(static_cast<size_t>(n), 0);
    for (size_t f = 0; f < faces_.size(); ++f) {
      for (int c = 0; c < 3; ++c) {
        faces_[f][c] = triangles(static_cast<Eigen::Index>(f), c);
        vertex_faces_[static_cast<size_t>(faces_[f][c])].push_back(static_cast<int32_t>(f));
      }
      // Area-weighted plane quadric, so a sliver does not weigh like a full triangle.
      const V3 a = position(faces_[f][0]), b = position(faces_[f][1]), c = position(faces_[f][2]);
      V3 normal = (b - a).cross(c - a);
      const double twice_area = normal.norm();
      if (twice_area == 0) continue;
      normal /= twice_area;
      Eigen::Vector4d plane;
      plane << normal, -normal.dot(a);
      const Eigen::Matrix4d k = (0.5 * twice_area) * plane * plane.transpose();
      for (int corner = 0; corner < 3; ++corner) quadrics_[static_cast<size_t>(faces_[f][corner])] += k;
    }
    double edge_sum = 0;
    for (size_t f = 0; f < faces_.size(); ++f)
      for (int c = 0; c < 3; ++c)
        edge_sum += (position(faces_[f][c]) - position(faces_[f][(c + 1) % 3])).norm();
    mean_edge_ = faces_.empty() ? 0 : edge_sum / (3.0 * static_cast<double>(faces_.size()));
    weld_length_ = 1e-4 * mean_edge_;
    for (size_t v = 0; v < vertex_faces_.size(); ++v) {
      if (vertex_faces_[v].empty()) continue;
      ++live_vertices_;
      if (options.importance) quadrics_[v] *= options.importance(position(static_cast<int32_t>(v)));
    }
  }

  DecimationResult run() {
    DecimationResult result;
    fill_queue();
    // A refused collapse may become admissible once its neighbourhood changes. Refused candidates
    // wait in `refused` and go back to the queue whenever its cheapest cost has doubled since they
    // last did (and when it runs dry), as long as some collapse happened meanwhile: the order never
    // runs far ahead into expensive collapses while cheap ones wait, and it always terminates.
    std::vector<Refused> refused;
    double requeued_at = 0;  // the queue's cheapest cost when the refused last went back
    size_t collapses_at_requeue = 0;
    while (live_vertices_ > options_.target_vertices) {
      const bool progressed =
          result.collapses > collapses_at_requeue;  // else the refused would be refused again
      const bool dry = heap_.empty();
      if (dry || (!refused.empty() && progressed && heap_.front().cost > 2 * requeued_at)) {
        if (refused.empty() || !progressed) break;
        requeued_at = dry ? 0 : heap_.front().cost;
        collapses_at_requeue = result.collapses;
        // Only those whose fans changed since: the others would be refused again.
        size_t waiting = 0;
        for (const Refused& r : refused) {
          if (!current(r.candidate)) continue;
          if (touched_[static_cast<size_t>(r.candidate.lo)] != r.touched_lo ||
              touched_[static_cast<size_t>(r.candidate.hi)] != r.touched_hi)
            enqueue(r.candidate);
          else
            refused[waiting++] = r;
        }
        refused.resize(waiting);
        continue;
      }
      std::pop_heap(heap_.begin(), heap_.end(), Costlier());
      const Candidate c = heap_.back();
      heap_.pop_back();
      if (!current(c)) continue;
      V3 target;
      placement(c.lo, c.hi, target);
      if (!admissible(c.lo, c.hi, target)) {
        refused.push_back({c, touched_[static_cast<size_t>(c.lo)], touched_[static_cast<size_t>(c.hi)]});
        continue;
      }
      collapse(c.lo, c.hi, target);
      ++result.collapses;
    }
    result.reached_target = live_vertices_ <= options_.target_vertices;
    write_back();
    return result;
  }

 private:
  V3 position(int32_t v) const { return vertices_.row(v).transpose(); }
  // Whether neither endpoint has changed since the candidate was computed.
  bool current(const Candidate& c) const {
    return stamps_[static_cast<size_t>(c.lo)] == c.stamp_lo &&
           stamps_[static_cast<size_t>(c.hi)] == c.stamp_hi &&
           !vertex_faces_[static_cast<size_t>(c.lo)].empty() &&
           !vertex_faces_[static_cast<size_t>(c.hi)].empty();
  }

  // Drops dead faces from a vertex's list, returning it.
  std::vector<int32_t>& faces_of(int32_t v) {
    std::vector<int32_t>& list = vertex_faces_[static_cast<size_t>(v)];
    list.erase(std::remove_if(list.begin(), list.end(),
                              [&](int32_t f) { return !face_alive_[static_cast<size_t>(f)]; }),
               list.end());
    return list;
  }

  // Sorted distinct neighbours of v.
  void neighbours(int32_t v, std::vector<int32_t>& out) {
    out.clear();
    for (int32_t f : faces_of(v))
      for (int c = 0; c < 3; ++c)
        if (faces_[static_cast<size_t>(f)][c] != v) out.push_back(faces_[static_cast<size_t>(f)][c]);
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
  }

  void push(int32_t u, int32_t w) {
    const int32_t lo = std::min(u, w), hi = std::max(u, w);
    V3 unused;
    enqueue({placement(lo, hi, unused), lo, hi, stamps_[static_cast<size_t>(lo)],
             stamps_[static_cast<size_t>(hi)]});
  }

  // Most entries go stale (an endpoint changed) before they are popped; when they outnumber the
  // live edges several times, they are dropped in one sweep so the heap stays small.
  void enqueue(const Candidate& c) {
    heap_.push_back(c);
    std::push_heap(heap_.begin(), heap_.end(), Costlier());
    // (At least live_vertices_ pushes between sweeps, so a sweep costs O(1) per push.)
    if (heap_.size() > 4 * live_vertices_ && heap_.size() > 1024 + swept_size_ + live_vertices_) {
      heap_.erase(std::remove_if(heap_.begin(), heap_.end(), [&](const Candidate& e) { return !current(e); }),
                  heap_.end());
      std::make_heap(heap_.begin(), heap_.end(), Costlier());
      swept_size_ = heap_.size();
    }
  }

  // Where the collapse of edge lo-hi puts the vertex, and the quadric error there.
  double placement(int32_t lo, int32_t hi, V3& best) const {
    const Eigen::Matrix4d q = quadrics_[static_cast<size_t>(lo)] + quadrics_[static_cast<size_t>(hi)];
    auto cost = [&](const V3& p) {
      Eigen::Vector4d h;
      h << p, 1.0;
      return std::max(0.0, h.dot(q * h));
    };
    const V3 pl = position(lo), ph = position(hi), mid = 0.5 * (pl + ph);
    // Optimal placement where the quadric is well conditioned and its minimum is near the edge;
    // else the best of the endpoints and the midpoint.
    const Eigen::Matrix3d a = q.topLeftCorner<3, 3>();
    const double scale = a.trace() / 3;
    best = mid;
    double best_cost = cost(mid);
    bool optimal = false;
    const double det = a.determinant();
    if (scale > 0 && std::abs(det) > 1e-9 * scale * scale * scale) {
      const V3 p = a.ldlt().solve(-q.topRightCorner<3, 1>());
      if (p.allFinite() && (p - mid).norm() <= (ph - pl).norm()) {
        best = p;
        best_cost = cost(p);
        optimal = true;
      }
    }
    if (!optimal)
      for (const V3& p : {pl, ph}) {
        const double c = cost(p);
        if (c < best_cost) {
          best_cost = c;
          best = p;
        }
      }
    return best_cost;
  }

  void fill_queue() {
    for (size_t f = 0; f < faces_.size(); ++f) {
      if (!face_alive_[f]) continue;
      for (int c = 0; c < 3; ++c) {
        const int32_t a = faces_[f][c], b = faces_[f][(c + 1) % 3];
        if (a < b) push(a, b);  // each edge once (from the face that runs it upward)
      }
    }
  }

  bool admissible(int32_t lo, int32_t hi, const V3& p) {
    neighbours(lo, scratch_lo_);
    neighbours(hi, scratch_hi_);
    // The faces on the edge and their third vertices.
    shared_.clear();
    for (int32_t f : faces_of(lo)) {
      const auto& face = faces_[static_cast<size_t>(f)];
      if (face[0] == hi || face[1] == hi || face[2] == hi)
        for (int c = 0; c < 3; ++c)
          if (face[c] != lo && face[c] != hi) shared_.push_back(face[c]);
    }
    if (shared_.size() != 2) return false;  // not an interior manifold edge
    std::sort(shared_.begin(), shared_.end());
    common_.clear();
    std::set_intersection(scratch_lo_.begin(), scratch_lo_.end(), scratch_hi_.begin(), scratch_hi_.end(),
                          std::back_inserter(common_));
    // Link condition: the only common neighbours are the two opposite vertices; another would
    // pinch the surface (a handle or a tunnel closes).
    if (options_.check_link_condition && common_ != shared_) return false;
    // Valence >= 3 everywhere afterwards (a tetrahedron is not collapsed into a flat pair): the
    // merged vertex has the union of both neighbourhoods less the two of them.
    if (scratch_lo_.size() + scratch_hi_.size() < common_.size() + 2 + 3) return false;
    for (int32_t x : shared_)
      if (faces_of(x).size() < 4) return false;  // on a manifold fan, faces = neighbours
    // The faces that survive, moved: no flip, no sharp turn, and no sliver worse than the worst
    // triangle around the edge before (so collapses that remove the input's slivers stay
    // possible). An edge far shorter than the mesh's edges (a cluster of vertices around a node
    // where the extracted field was zero) is welded with only the flip test, and that only for
    // faces that are not tiny: the move is negligible and tiny faces' normals say nothing.
    const bool weld = (position(lo) - position(hi)).norm() < weld_length_;
    double worst_before = 1, worst_after = 1;
    for (int32_t v : {lo, hi})
      for (int32_t f : faces_of(v)) {
        const auto& face = faces_[static_cast<size_t>(f)];
        bool on_edge = false;
        V3 before[3], after[3];
        for (int c = 0; c < 3; ++c) {
          on_edge = on_edge || (face[c] != v && (face[c] == lo || face[c] == hi));
          before[c] = position(face[c]);
          after[c] = face[c] == lo || face[c] == hi ? p : before[c];
        }
        worst_before = std::min(worst_before, triangle_quality(before[0], before[1], before[2]));
        if (on_edge) continue;
        const V3 n0 = (before[1] - before[0]).cross(before[2] - before[0]);
        const V3 n1 = (after[1] - after[0]).cross(after[2] - after[0]);
        const double l0 = n0.norm(), l1 = n1.norm();
        if (weld) {
          if (l0 > weld_length_ * mean_edge_ && n0.dot(n1) < 0) return false;
          continue;
        }
        if (l1 == 0) return false;
        if (l0 > 0 && n0.dot(n1) < cos_max_turn_ * l0 * l1) return false;
        worst_after = std::min(worst_after, triangle_quality(after[0], after[1], after[2]));
      }
    return weld || worst_after >= options_.min_triangle_quality || worst_after >= worst_before;
  }

  void collapse(int32_t lo, int32_t hi, const V3& p) {
    for (int32_t f : faces_of(hi)) {
      auto& face = faces_[static_cast<size_t>(f)];
      if (face[0] == lo || face[1] == lo || face[2] == lo) {
        face_alive_[static_cast<size_t>(f)] = false;
        continue;
      }
      for (int c = 0; c < 3; ++c)
        if (face[c] == hi) face[c] = lo;
      vertex_faces_[static_cast<size_t>(lo)].push_back(f);
    }
    vertex_faces_[static_cast<size_t>(hi)].clear();
    faces_of(lo);
    std::sort(vertex_faces_[static_cast<size_t>(lo)].begin(), vertex_faces_[static_cast<size_t>(lo)].end());
    vertices_.row(lo) = p.transpose();
    quadrics_[static_cast<size_t>(lo)] += quadrics_[static_cast<size_t>(hi)];
    ++stamps_[static_cast<size_t>(lo)];
    ++stamps_[static_cast<size_t>(hi)];
    --live_vertices_;
    neighbours(lo, scratch_lo_);
    ++touched_[static_cast<size_t>(lo)];
    for (int32_t w : scratch_lo_) {
      ++touched_[static_cast<size_t>(w)];  // every face whose shape or links changed holds lo
      push(lo, w);
    }
  }

  void write_back() {
    std::vector<int32_t> remap(static_cast<size_t>(vertices_.rows()), -1);
    int32_t kept = 0;
    for (size_t v = 0; v < remap.size(); ++v)
      if (!faces_of(static_cast<int32_t>(v)).empty()) remap[v] = kept++;
    Vertices vertices(kept, 3);
    for (size_t v = 0; v < remap.size(); ++v)
      if (remap[v] >= 0) vertices.row(remap[v]) = vertices_.row(static_cast<Eigen::Index>(v));
    size_t alive = static_cast<size_t>(std::count(face_alive_.begin(), face_alive_.end(), true));
    Triangles triangles(static_cast<Eigen::Index>(alive), 3);
    Eigen::Index row = 0;
    for (size_t f = 0; f < faces_.size(); ++f) {
      if (!face_alive_[f]) continue;
      for (int c = 0; c < 3; ++c) triangles(row, c) = remap[static_cast<size_t>(faces_[f][c])];
      ++row;
    }
    vertices_ = std::move(vertices);
    triangles_ = std::move(triangles);
  }

  Vertices& vertices_;
  Triangles& triangles_;
  const DecimationOptions& options_;
  double cos_max_turn_ = 0.5;
  double mean_edge_ = 0;
  double weld_length_ = 0;
  std::vector<std::array<int32_t, 3>> faces_;
  std::vector<bool> face_alive_;
  std::vector<std::vector<int32_t>> vertex_faces_;
  std::vector<Eigen::Matrix4d, Eigen::aligned_allocator<Eigen::Matrix4d>> quadrics_;
  std::vector<uint32_t> stamps_;   // bumped when a vertex's quadric or position changes
  std::vector<uint32_t> touched_;  // bumped when any face around a vertex changes
  size_t live_vertices_ = 0;
  std::vector<Candidate> heap_;  // a binary heap, cheapest first
  size_t swept_size_ = 0;
  std::vector<int32_t> scratch_lo_, scratch_hi_, shared_, common_;
};

}  // namespace

DecimationResult decimate(Vertices& vertices, Triangles& triangles, const DecimationOptions& options) {
  return Decimator(vertices, triangles, options).run();
}

}  // namespace ctrlavatar::geometry
