#include "geometry/mesh/metrics.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "geometry/mesh/mesh_distance.hpp"
#include "geometry/mesh/winding_number.hpp"

namespace ctrlavatar::geometry {

namespace {

// splitmix64: a fixed, portable stream (std:: distributions differ between library versions).
struct Random {
  uint64_t state;
  uint64_t next() {
    uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }  // [0, 1)
};

Eigen::Vector3d face_normal(const Vertices& v, const Triangles& t, int f) {
  const Eigen::Vector3d a = v.row(t(f, 0)).transpose();
  const Eigen::Vector3d n = (v.row(t(f, 1)).transpose() - a).cross(v.row(t(f, 2)).transpose() - a);
  const double len = n.norm();
  return len > 0 ? Eigen::Vector3d(n / len) : Eigen::Vector3d::Zero();
}

bool in_region(const std::string& region, uint8_t label) {
  if (region == "hands") return label == 2 || label == 3;
  if (region == "face") return label == 1;
  return true;
}

// One direction: samples of `from` against the tree of `to`.
struct Direction {
  std::vector<double> distance;
  std::vector<double> nc;
  std::vector<uint8_t> label;  // empty when neither mesh has labels
};

Direction measure(const Vertices& fv, const Triangles& ft, const SurfaceSamples& s,
                  const std::vector<uint8_t>& from_labels, const TriangleTree& to,
                  const std::vector<uint8_t>& to_labels, DeviceTriangleTree* device) {
  const ClosestHits h = device ? device->closest(s.points) : to.closest(s.points);
  Direction d;
  d.distance = h.distance;
  const size_t n = h.distance.size();
  d.nc.resize(n);
  for (size_t i = 0; i < n; ++i) {
    if (h.triangle[i] < 0) throw std::runtime_error("mesh metrics: a sample found no closest triangle");
    d.nc[i] = std::abs(
        face_normal(fv, ft, s.triangle[i]).dot(face_normal(to.vertices(), to.triangles(), h.triangle[i])));
  }
  if (!from_labels.empty()) {
    d.label.resize(n);
    for (size_t i = 0; i < n; ++i)
      d.label[i] = from_labels[static_cast<size_t>(ft(s.triangle[i], s.nearest_corner[i]))];
  } else if (!to_labels.empty()) {
    d.label.resize(n);
    for (size_t i = 0; i < n; ++i) {
      int best = 0;
      double bd = INFINITY;
      for (int c = 0; c < 3; ++c) {
        const double e =
            (to.vertices().row(to.triangles()(h.triangle[i], c)) - h.point.row(static_cast<Eigen::Index>(i)))
                .squaredNorm();
        if (e < bd) bd = e, best = c;
      }
      d.label[i] = to_labels[static_cast<size_t>(to.triangles()(h.triangle[i], best))];
    }
  }
  return d;
}

void summarise(const Direction& d, const std::string& region, size_t& count, double& mean, double& max,
               double& nc) {
  count = 0;
  double sum = 0, nsum = 0;
  max = 0;
  for (size_t i = 0; i < d.distance.size(); ++i) {
    if (!d.label.empty() && !in_region(region, d.label[i])) continue;
    ++count;
    sum += d.distance[i];
    nsum += d.nc[i];
    max = std::max(max, d.distance[i]);
  }
  mean = count ? sum / static_cast<double>(count) : 0.0;
  nc = count ? nsum / static_cast<double>(count) : 0.0;
}

double box_volume(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  return (hi - lo).cwiseMax(0.0).prod();
}

void mesh_box(const TriangleMesh& m, Eigen::Vector3d& lo, Eigen::Vector3d& hi) {
  float l[3], h[3];
  bounds(m, l, h);
  lo = Eigen::Vector3d(l[0], l[1], l[2]);
  hi = Eigen::Vector3d(h[0], h[1], h[2]);
}

}  // namespace

Vertices mesh_vertices(const TriangleMesh& mesh) {
  Vertices v(static_cast<Eigen::Index>(mesh.vertex_count()), 3);
  for (size_t i = 0; i < mesh.vertex_count(); ++i)
    for (int k = 0; k < 3; ++k)
      v(static_cast<Eigen::Index>(i), k) = mesh.positions[3 * i + static_cast<size_t>(k)];
  return v;
}

Triangles mesh_triangles(const TriangleMesh& mesh) {
  Triangles t(static_cast<Eigen::Index>(mesh.triangle_count()), 3);
  for (size_t i = 0; i < mesh.triangle_count(); ++i)
    for (int k = 0; k < 3; ++k)
      t(static_cast<Eigen::Index>(i), k) =
          static_cast<int32_t>(mesh.triangles[3 * i + static_cast<size_t>(k)]);
  return t;
}

SurfaceSamples sample_surface(const Vertices& v, const Triangles& t, size_t n, uint64_t seed) {
  std::vector<double> cumulative(static_cast<size_t>(t.rows()));
  double total = 0;
  for (Eigen::Index f = 0; f < t.rows(); ++f) {
    const Eigen::Vector3d a = v.row(t(f, 0)).transpose();
    total += 0.5 * (v.row(t(f, 1)).transpose() - a).cross(v.row(t(f, 2)).transpose() - a).norm();
    cumulative[static_cast<size_t>(f)] = total;
  }
  if (!(total > 0) || !std::isfinite(total))
    throw std::invalid_argument("surface samples: the mesh has no area");
  Random rng{seed * 0x2545F4914F6CDD1Dull + 0x1234567ull};
  SurfaceSamples s;
  s.points.resize(static_cast<Eigen::Index>(n), 3);
  s.triangle.resize(n);
  s.nearest_corner.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const double pick = rng.uniform() * total;
    // The first triangle whose cumulative area exceeds the pick: zero-area faces are never chosen.
    const auto it = std::upper_bound(cumulative.begin(), cumulative.end(), pick);
    const int f = static_cast<int>(std::min<std::ptrdiff_t>(it - cumulative.begin(), t.rows() - 1));
    const double r1 = std::sqrt(rng.uniform()), r2 = rng.uniform();
    const double w[3] = {1 - r1, r1 * (1 - r2), r1 * r2};
    s.points.row(static_cast<Eigen::Index>(i)) =
        w[0] * v.row(t(f, 0)) + w[1] * v.row(t(f, 1)) + w[2] * v.row(t(f, 2));
    s.triangle[i] = f;
    s.nearest_corner[i] = static_cast<int>(std::max_element(w, w + 3) - w);
  }
  return s;
}

MeshMetrics compare_meshes(const TriangleMesh& a, const TriangleMesh& b, const MetricsOptions& options,
                           ocl::Context* ctx, const std::vector<std::uint8_t>& labels_a,
                           const std::vector<std::uint8_t>& labels_b) {
  if (!labels_a.empty() && labels_a.size() != a.vertex_count())
    throw std::invalid_argument("mesh metrics: " + std::to_string(labels_a.size()) + " labels for mesh A's " +
                                std::to_string(a.vertex_count()) + " vertices");
  if (!labels_b.empty() && labels_b.size() != b.vertex_count())
    throw std::invalid_argument("mesh metrics: " + std::to_string(labels_b.size()) + " labels for mesh B's " +
                                std::to_string(b.vertex_count()) + " vertices");
  if (options.samples == 0) throw std::invalid_argument("mesh metrics: zero samples");
  const Vertices va = mesh_vertices(a), vb = mesh_vertices(b);
  const Triangles ta = mesh_triangles(a), tb = mesh_triangles(b);
  const SurfaceSamples sa = sample_surface(va, ta, options.samples, 2 * options.seed),
                       sb = sample_surface(vb, tb, options.samples, 2 * options.seed + 1);
  const TriangleTree tree_a(va, ta), tree_b(vb, tb);

  MeshMetrics m;
  const bool large = options.samples >= 100000 || std::max(ta.rows(), tb.rows()) >= 200000;
  m.distances_on_device = ctx && (options.distances == DistanceBackend::Device ||
                                  (options.distances == DistanceBackend::Automatic && large));
  if (options.distances == DistanceBackend::Device && !ctx)
    throw std::invalid_argument("mesh metrics: device distances need an OpenCL device");
  Direction ab, ba;
  if (m.distances_on_device) {
    DeviceTriangleTree da(*ctx, tree_a), db(*ctx, tree_b);
    ab = measure(va, ta, sa, labels_a, tree_b, labels_b, &db);
    ba = measure(vb, tb, sb, labels_b, tree_a, labels_a, &da);
  } else {
    ab = measure(va, ta, sa, labels_a, tree_b, labels_b, nullptr);
    ba = measure(vb, tb, sb, labels_b, tree_a, labels_a, nullptr);
  }
  const bool labelled = !ab.label.empty();
  for (const char* region : {"all", "hands", "face"}) {
    if (!labelled && std::string(region) != "all") continue;
    RegionMetrics r;
    r.region = region;
    double nab = 0, nba = 0;
    summarise(ab, region, r.samples_a, r.mean_a_to_b_mm, r.max_a_to_b_mm, nab);
    summarise(ba, region, r.samples_b, r.mean_b_to_a_mm, r.max_b_to_a_mm, nba);
    if (r.samples_a == 0 || r.samples_b == 0) continue;  // the region is on neither mesh
    for (double* x : {&r.mean_a_to_b_mm, &r.mean_b_to_a_mm, &r.max_a_to_b_mm, &r.max_b_to_a_mm}) *x *= 1000.0;
    r.cd_mm = 0.5 * (r.mean_a_to_b_mm + r.mean_b_to_a_mm);
    r.cd_max_mm = 0.5 * (r.max_a_to_b_mm + r.max_b_to_a_mm);
    r.nc = 0.5 * (nab + nba);
    m.regions.push_back(r);
  }

  Eigen::Vector3d alo, ahi, blo, bhi;
  mesh_box(a, alo, ahi);
  mesh_box(b, blo, bhi);
  const double inter = box_volume(alo.cwiseMax(blo), ahi.cwiseMin(bhi));
  const double uni = box_volume(alo, ahi) + box_volume(blo, bhi) - inter;
  m.bbox_iou = uni > 0 ? inter / uni : std::numeric_limits<double>::quiet_NaN();

  if (ctx && options.volume_samples > 0) {
    const Eigen::Vector3d lo = alo.cwiseMin(blo), hi = ahi.cwiseMax(bhi), e = hi - lo;
    const double vol = box_volume(lo, hi);
    m.volume_iou = std::numeric_limits<double>::quiet_NaN();
    if (vol > 0) {
      // Cubic-ish cells, one jittered point each: the error of a stratified estimate falls faster
      // than 1/√n for a smooth boundary.
      const double h = std::cbrt(vol / static_cast<double>(options.volume_samples));
      int cells[3];
      for (int k = 0; k < 3; ++k) cells[k] = std::max(1, static_cast<int>(std::lround(e[k] / h)));
      Random rng{options.seed * 0x9E3779B97F4A7C15ull + 77};
      auto inside = [](const Eigen::Vector3d& q, const Eigen::Vector3d& l, const Eigen::Vector3d& u) {
        return (q.array() >= l.array()).all() && (q.array() <= u.array()).all();
      };
      std::vector<float> q;
      for (int z = 0; z < cells[2]; ++z)
        for (int y = 0; y < cells[1]; ++y)
          for (int x = 0; x < cells[0]; ++x) {
            const int idx[3] = {x, y, z};
            Eigen::Vector3d p;
            for (int k = 0; k < 3; ++k) p[k] = lo[k] + (idx[k] + rng.uniform()) * e[k] / cells[k];
            if (!inside(p, alo, ahi) && !inside(p, blo, bhi)) continue;  // outside both meshes' boxes
            for (int k = 0; k < 3; ++k) q.push_back(static_cast<float>(p[k]));
          }
      m.volume_points = q.size() / 3;
      WindingNumbers wa(*ctx, a), wb(*ctx, b);
      // Chunks by the device's memory: 3 floats in and 1 out per point, at most a quarter of it.
      const size_t chunk =
          std::max<size_t>(1024, std::min(static_cast<size_t>(ctx->device().max_alloc_bytes) / 12,
                                          static_cast<size_t>(ctx->device().global_mem_bytes) / 4 / 16));
      size_t both = 0, either = 0;
      for (size_t start = 0; start < m.volume_points; start += chunk) {
        const size_t n = std::min(chunk, m.volume_points - start);
        const std::vector<float> part(q.begin() + static_cast<std::ptrdiff_t>(3 * start),
                                      q.begin() + static_cast<std::ptrdiff_t>(3 * (start + n)));
        const auto ia = inside_labels(wa.evaluate(part)), ib = inside_labels(wb.evaluate(part));
        for (size_t i = 0; i < n; ++i) {
          both += ia[i] && ib[i];
          either += ia[i] || ib[i];
        }
      }
      if (either > 0) m.volume_iou = static_cast<double>(both) / static_cast<double>(either);
    }
  }
  return m;
}

}  // namespace ctrlavatar::geometry
