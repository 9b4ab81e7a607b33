#include "geometry/deform/broyden_deformer.hpp"

#include <Eigen/LU>

#include "geometry/deform/lbs.hpp"
#include "host/base/errors.hpp"
#include "host/ocl/kernel.hpp"

namespace ctrlavatar::geometry {

std::vector<float> invert_affine12(const std::vector<float>& t) {
  std::vector<float> out(t.size());
  for (size_t j = 0; j < t.size() / 12; ++j) to_affine12(from_affine12(&t[12 * j]).inverse(), &out[12 * j]);
  return out;
}

BroydenDeformer::BroydenDeformer(ocl::Context& ctx, BroydenOptions options)
    : ctx_(ctx),
      options_(options),
      program_(ctx.program("deform_skinning_grid.cl",
                           options.mutate_backward ? "-DCTRLAVATAR_MUTATE_BACKWARD=1" : "")) {}

void BroydenDeformer::solve(const SkinningGrid& grid, const ocl::Buffer<float>& x_d, size_t count,
                            const ocl::Buffer<int>& init_bones, size_t inits,
                            const ocl::Buffer<float>& inverse_bones, DeformerRoots& r) {
  if (x_d.size() < 3 * count || init_bones.size() < count * inits)
    throw ArgumentError("deformer: " + x_d.describe() + " / " + init_bones.describe() + " hold fewer than " +
                        std::to_string(count) + " points");
  if (inverse_bones.size() < 12 * grid.joints())
    throw ArgumentError("deformer: " + inverse_bones.describe() + " needs " + std::to_string(grid.joints()) +
                        " transforms");
  const size_t total = count * inits;
  if (r.x.size() < 3 * total) {
    r.x = ocl::Buffer<float>(ctx_, 3 * total, "deformer roots");
    r.residual = ocl::Buffer<float>(ctx_, total, "deformer residuals");
    r.valid = ocl::Buffer<int>(ctx_, total, "deformer valid");
    r.iterations = ocl::Buffer<int>(ctx_, total, "deformer iterations");
  }
  r.count = count;
  r.inits = inits;
  const auto& spec = grid.spec();
  ocl::Kernel k(program_, "broyden_grid");
  k.set_args(x_d, init_bones, inverse_bones, grid.transforms(), spec.lo4(), spec.hi4(), spec.n4(),
             cl_uint(count), cl_uint(inits), cl_int(options_.max_iterations), options_.converged,
             options_.diverged, cl_int(options_.exact_initial_jacobian ? 1 : 0), r.x, r.residual, r.valid,
             r.iterations);
  k.launch1d(ctx_.queue(), total, 64);
  dedup(r);
}

void BroydenDeformer::dedup(DeformerRoots& r) {
  ocl::Kernel k(program_, "roots_dedup");
  k.set_args(r.x, r.valid, cl_uint(r.count), cl_uint(r.inits), options_.duplicate_distance);
  k.launch1d(ctx_.queue(), r.count, 64);
}

void BroydenDeformer::choose(const DeformerRoots& r, const ocl::Buffer<float>& score, ocl::Buffer<float>& x,
                             ocl::Buffer<int>& chosen) {
  if (score.size() < r.count * r.inits || x.size() < 3 * r.count || chosen.size() < r.count)
    throw ArgumentError("deformer choose: score, x or chosen buffer too small for " +
                        std::to_string(r.count) + " points");
  ocl::Kernel k(program_, "roots_choose");
  k.set_args(r.x, r.valid, score, cl_uint(r.count), cl_uint(r.inits), x, chosen);
  k.launch1d(ctx_.queue(), r.count, 64);
}

void BroydenDeformer::backward(const SkinningGrid& grid, const ocl::Buffer<float>& x,
                               const ocl::Buffer<int>& chosen, const ocl::Buffer<float>& grad_x, size_t count,
                               ocl::Buffer<float>& grad_grid) {
  const size_t V = grid.spec().nodes();
  if (grad_grid.size() < 12 * V)
    throw ArgumentError("deformer backward: " + grad_grid.describe() + " is too small");
  if (count == 0) {
    grad_grid.fill(ctx_.queue(), 0.0f);
    return;
  }
  if (contrib_.size() < count * 8 * 12) {
    contrib_ = ocl::Buffer<float>(ctx_, count * 8 * 12, "implicit-gradient contributions");
    node_ = ocl::Buffer<int>(ctx_, count * 8, "implicit-gradient nodes");
  }
  const auto& spec = grid.spec();
  ocl::Kernel k(program_, "grid_root_backward");
  k.set_args(x, grad_x, chosen, grid.transforms(), spec.lo4(), spec.hi4(), spec.n4(), cl_uint(count),
             contrib_, node_);
  k.launch1d(ctx_.queue(), count, 64);

  // A stable counting sort of (point, corner) entries by node gives each node its list in a
  // fixed order, so the sum below is deterministic without atomics.
  std::vector<int> node(count * 8);
  node_.download(ctx_.queue(), node.data(), node.size());
  std::vector<int> offsets(V + 1, 0), entries;
  for (int v : node)
    if (v >= 0) ++offsets[size_t(v) + 1];
  for (size_t v = 0; v < V; ++v) offsets[v + 1] += offsets[v];
  entries.resize(size_t(offsets[V]));
  std::vector<int> fill_at(offsets.begin(), offsets.end() - 1);
  for (size_t e = 0; e < node.size(); ++e)
    if (node[e] >= 0) entries[size_t(fill_at[size_t(node[e])]++)] = static_cast<int>(e);
  if (entries.empty()) entries.push_back(0);  // OpenCL has no empty buffers; offsets say none is used
  ocl::Buffer<int> off(ctx_, offsets, "gradient CSR offsets"), ent(ctx_, entries, "gradient CSR entries");
  ocl::Kernel gather(program_, "grid_gather_gradient");
  gather.set_args(contrib_, off, ent, cl_uint(V), grad_grid);
  gather.launch1d(ctx_.queue(), V, 64);
  ctx_.queue().finish();  // `off` and `ent` die with this scope
}

}  // namespace ctrlavatar::geometry
