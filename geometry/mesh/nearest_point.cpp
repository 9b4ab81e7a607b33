#include "geometry/mesh/nearest_point.hpp"

#include "host/ocl/kernel.hpp"

namespace ctrlavatar::geometry {

NearestResult nearest_points(ocl::Context& ctx, const std::vector<float>& queries,
                             const std::vector<float>& points) {
  const size_t nq = queries.size() / 3, np = points.size() / 3;
  NearestResult r;
  if (nq == 0) return r;
  if (np == 0) throw ocl::Error("nearest_points: no points to search");
  ocl::Buffer<float> q(ctx, queries, "nearest queries"), p(ctx, points, "nearest points");
  ocl::Buffer<int> idx(ctx, nq, "nearest index");
  ocl::Buffer<float> d2(ctx, nq, "nearest distance2");
  ocl::Kernel k(ctx.program("mesh_nearest.cl"), "nearest_point");
  k.set_args(q, p, cl_uint(nq), cl_uint(np), idx, d2);
  k.launch1d(ctx.queue(), nq, 64);
  r.index = idx.download(ctx.queue());
  r.distance2 = d2.download(ctx.queue());
  return r;
}

}  // namespace ctrlavatar::geometry
