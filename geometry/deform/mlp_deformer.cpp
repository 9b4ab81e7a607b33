#include "geometry/deform/mlp_deformer.hpp"

#include <algorithm>

#include "host/base/errors.hpp"
#include "host/ocl/kernel.hpp"

namespace ctrlavatar::geometry {

MlpDeformer::MlpDeformer(ocl::Context& ctx, BroydenOptions options)
    : ctx_(ctx),
      options_(options),
      program_(ctx.program("deform_mlp.cl", options.mutate_backward ? "-DCTRLAVATAR_MUTATE_BACKWARD=1" : "")),
      grid_ops_(ctx, options) {}

void MlpDeformer::solve(SkinningField& field, const ocl::Buffer<float>& bones,
                        const ocl::Buffer<float>& inverse_bones, const ocl::Buffer<float>& x_d, size_t count,
                        const ocl::Buffer<int>& init_bones, size_t inits, DeformerRoots& r) {
  const size_t rows = count * inits, J = field.joints();
  if (x_d.size() < 3 * count || init_bones.size() < rows)
    throw ArgumentError("MLP deformer: " + x_d.describe() + " / " + init_bones.describe() +
                        " hold fewer than " + std::to_string(count) + " points");
  if (bones.size() < 12 * J || inverse_bones.size() < 12 * J)
    throw ArgumentError("MLP deformer: bone transforms for " + std::to_string(J) + " joints needed");
  auto& q = ctx_.queue();
  if (x_prev_.size() < 3 * rows) {
    x_prev_ = ocl::Buffer<float>(ctx_, 3 * rows, "MLP deformer previous x");
    g_prev_ = ocl::Buffer<float>(ctx_, 3 * rows, "MLP deformer previous g");
    jinv_ = ocl::Buffer<float>(ctx_, 9 * rows, "MLP deformer inverse Jacobians");
    best_ = ocl::Buffer<float>(ctx_, 3 * rows, "MLP deformer best x");
    best_norm_ = ocl::Buffer<float>(ctx_, rows, "MLP deformer best |g|");
    state_ = ocl::Buffer<int>(ctx_, rows, "MLP deformer row state");
  }
  if (r.x.size() < 3 * rows) {
    r.x = ocl::Buffer<float>(ctx_, 3 * rows, "deformer roots");
    r.residual = ocl::Buffer<float>(ctx_, rows, "deformer residuals");
    r.valid = ocl::Buffer<int>(ctx_, rows, "deformer valid");
    r.iterations = ocl::Buffer<int>(ctx_, rows, "deformer iterations");
  }
  r.count = count;
  r.inits = inits;
  x_.reshape(ctx_, rows, 3, 1, "MLP deformer x");

  ocl::Kernel init(program_, "broyden_mlp_init");
  init.set_args(x_d, init_bones, inverse_bones, cl_uint(count), cl_uint(inits), x_.buffer(), best_,
                best_norm_, state_, r.iterations);
  init.launch1d(q, rows, 64);
  if (active_.size() < rows) active_ = ocl::Buffer<cl_uint>(ctx_, rows, "MLP deformer active rows");
  ocl::Kernel gather(program_, "broyden_mlp_gather");
  ocl::Kernel step(program_, "broyden_mlp_step");
  evaluations_ = 0;
  row_evaluations_ = 0;
  std::vector<int> state(rows);
  std::vector<cl_uint> active;
  active.reserve(rows);
  for (int it = 0; it <= options_.max_iterations; ++it) {
    // The rows still active (read back: a small blocking transfer), packed for the field.
    state_.download(q, state.data(), rows);
    active.clear();
    for (size_t row = 0; row < rows; ++row)
      if (state[row] == 0) active.push_back(cl_uint(row));
    if (active.empty()) break;
    const size_t m = active.size();
    active_.upload(q, active.data(), m);
    xa_.reshape(ctx_, m, 3, 1, "MLP deformer active x");
    gather.set_args(active_, x_.buffer(), xa_.buffer(), cl_uint(m));
    gather.launch1d(q, m, 64);
    const bool first = it == 0;
    // The exact first Jacobian needs the tangent pass; every other step only the weights.
    const nn::Tensor& w =
        first && options_.exact_initial_jacobian ? field.evaluate(ctx_, xa_, true) : field.weights(ctx_, xa_);
    ++evaluations_;
    row_evaluations_ += m;
    step.set_args(active_, cl_uint(m), x_d, bones, w.buffer(), cl_int(first ? 1 : 0),
                  cl_int(options_.exact_initial_jacobian ? 1 : 0), cl_uint(inits), cl_uint(J),
                  options_.converged, options_.diverged, x_.buffer(), x_prev_, g_prev_, jinv_, best_,
                  best_norm_, state_, r.iterations);
    step.launch1d(q, m, 64);
  }
  ocl::Kernel finish(program_, "broyden_mlp_finish");
  finish.set_args(best_, best_norm_, cl_uint(rows), options_.converged, r.x, r.residual, r.valid);
  finish.launch1d(q, rows, 64);
  grid_ops_.dedup(r);
}

void MlpDeformer::backward(SkinningField& field, const ocl::Buffer<float>& bones,
                           const ocl::Buffer<float>& x_c, const ocl::Buffer<int>& chosen,
                           const ocl::Buffer<float>& grad_x, size_t count) {
  if (count == 0) return;
  const size_t J = field.joints();
  auto& q = ctx_.queue();
  // Roots without a valid choice hold NaN: evaluate the field at 0 there (their gradient is zero).
  xc_.reshape(ctx_, count, 3, 1, "MLP deformer roots");
  xc_.buffer().copy_from(q, x_c, 3 * count);
  std::vector<float> host(3 * count);
  xc_.buffer().download(q, host.data(), host.size());
  bool fixed = false;
  for (auto& v : host)
    if (!std::isfinite(v)) v = 0.0f, fixed = true;
  if (fixed) xc_.buffer().upload(q, host.data(), host.size());

  const nn::Tensor& w4 = field.evaluate(ctx_, xc_, /*with_jacobian=*/true);
  d_w_.reshape(ctx_, count, J, 1, "MLP deformer dL/dw");
  ocl::Kernel k(program_, "mlp_root_backward");
  k.set_args(xc_.buffer(), chosen, w4.buffer(), bones, grad_x, cl_uint(count), cl_uint(J), d_w_.buffer());
  k.launch1d(q, count, 64);
  field.evaluate(ctx_, xc_, /*with_jacobian=*/false);
  field.backward(ctx_, d_w_);
}

}  // namespace ctrlavatar::geometry
