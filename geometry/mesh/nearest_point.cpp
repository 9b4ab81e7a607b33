#include "geometry/mesh/nearest_point.hpp"

#include <algorithm>
#include <cmath>

#include "host/ocl/kernel.hpp"

namespace ctrlavatar::geometry {

namespace {

// Below this many query × point pairs the brute-force kernel is as fast as building a grid.
constexpr double kGridPairs = 4e7;

// The uniform grid over the points' box: about 4 cells per point in volume (a surface's points
// then share their occupied cells by the dozen), at most 256 per axis; a flat axis gets one cell.
struct Grid {
  int dims[3] = {1, 1, 1};
  float origin[3] = {0, 0, 0};
  float h = 1;
  float slack = 0;
  std::vector<cl_uint> cell_start;
  std::vector<float> sorted_points;
  std::vector<int> sorted_index;
};

Grid build_grid(const std::vector<float>& points) {
  const size_t np = points.size() / 3;
  double lo[3], hi[3];
  for (int a = 0; a < 3; ++a) lo[a] = hi[a] = points[size_t(a)];
  for (size_t i = 0; i < np; ++i)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], double(points[3 * i + size_t(a)]));
      hi[a] = std::max(hi[a], double(points[3 * i + size_t(a)]));
    }
  double extent = 0, magnitude = 0;
  for (int a = 0; a < 3; ++a)
    extent = std::max(extent, hi[a] - lo[a]),
    magnitude = std::max({magnitude, std::abs(lo[a]), std::abs(hi[a])});
  Grid g;
  if (extent == 0) extent = 1;  // every point in one place: one cell
  // Cell size from the volume of the non-flat axes (a flat set of points is binned in 2-D).
  double volume = 1;
  int axes = 0;
  for (int a = 0; a < 3; ++a)
    if (hi[a] - lo[a] > 1e-6 * extent) volume *= hi[a] - lo[a], ++axes;
  double h = axes == 0 ? extent : std::pow(volume / (4.0 * double(np)), 1.0 / double(axes));
  for (int a = 0; a < 3; ++a) h = std::max(h, (hi[a] - lo[a]) / 256.0);
  g.h = float(h);
  size_t cells = 1;
  for (int a = 0; a < 3; ++a) {
    g.origin[a] = float(lo[a]);
    g.dims[a] = std::max(1, int(std::floor((hi[a] - lo[a]) / double(g.h))) + 1);
    cells *= size_t(g.dims[a]);
  }
  // Float rounding of the distances and of the binning, far below any cell size.
  g.slack = float(1e-5 * (extent + magnitude));
  auto cell_of = [&](size_t i) {
    int c[3];
    for (int a = 0; a < 3; ++a)
      c[a] = std::clamp(int(std::floor((points[3 * i + size_t(a)] - g.origin[a]) / g.h)), 0, g.dims[a] - 1);
    return (size_t(c[2]) * size_t(g.dims[1]) + size_t(c[1])) * size_t(g.dims[0]) + size_t(c[0]);
  };
  // A counting sort: stable, so the points of a cell keep ascending indices.
  std::vector<size_t> cell(np);
  g.cell_start.assign(cells + 1, 0);
  for (size_t i = 0; i < np; ++i) ++g.cell_start[(cell[i] = cell_of(i)) + 1];
  for (size_t c = 0; c < cells; ++c) g.cell_start[c + 1] += g.cell_start[c];
  std::vector<cl_uint> next(g.cell_start.begin(), g.cell_start.end() - 1);
  g.sorted_points.resize(3 * np);
  g.sorted_index.resize(np);
  for (size_t i = 0; i < np; ++i) {
    const size_t k = next[cell[i]]++;
    g.sorted_index[k] = int(i);
    for (int a = 0; a < 3; ++a) g.sorted_points[3 * k + size_t(a)] = points[3 * i + size_t(a)];
  }
  return g;
}

}  // namespace

NearestResult nearest_points(ocl::Context& ctx, const std::vector<float>& queries,
                             const std::vector<float>& points, NearestSearch search,
                             const std::string& build_options) {
  const size_t nq = queries.size() / 3, np = points.size() / 3;
  NearestResult r;
  if (nq == 0) return r;
  if (np == 0) throw ocl::Error("nearest_points: no points to search");
  if (np > size_t(INT32_MAX)) throw ocl::Error("nearest_points: more than 2^31 points");
  const bool grid = search == NearestSearch::kGrid ||
                    (search == NearestSearch::kAuto && double(nq) * double(np) > kGridPairs);
  ocl::Buffer<float> q(ctx, queries, "nearest queries");
  ocl::Buffer<int> idx(ctx, nq, "nearest index");
  ocl::Buffer<float> d2(ctx, nq, "nearest distance2");
  if (grid) {
    const Grid g = build_grid(points);
    ocl::Buffer<float> p(ctx, g.sorted_points, "nearest sorted points");
    ocl::Buffer<int> order(ctx, g.sorted_index, "nearest sorted index");
    ocl::Buffer<cl_uint> start(ctx, g.cell_start, "nearest cell start");
    ocl::Kernel k(ctx.program("mesh_nearest.cl", build_options), "nearest_point_grid");
    k.set_args(q, p, order, start, cl_int(g.dims[0]), cl_int(g.dims[1]), cl_int(g.dims[2]), g.origin[0],
               g.origin[1], g.origin[2], g.h, g.slack, cl_uint(nq), idx, d2);
    k.launch1d(ctx.queue(), nq, 64);
    r.index = idx.download(ctx.queue());
    r.distance2 = d2.download(ctx.queue());
    return r;
  }
  ocl::Buffer<float> p(ctx, points, "nearest points");
  ocl::Kernel k(ctx.program("mesh_nearest.cl", build_options), "nearest_point");
  k.set_args(q, p, cl_uint(nq), cl_uint(np), idx, d2);
  k.launch1d(ctx.queue(), nq, 64);
  r.index = idx.download(ctx.queue());
  r.distance2 = d2.download(ctx.queue());
  return r;
}

}  // namespace ctrlavatar::geometry
