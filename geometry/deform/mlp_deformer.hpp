#pragma once
// The deformer with the skinning MLP in the loop (kernels/deform_mlp.cl): per (point, initial
// bone), Broyden on g(x) = LBS(x; w(x)) - x_d, the host alternating one field evaluation of every
// row (with dw/dx on the first step, for the exact initial Jacobian) and one update kernel. Slower
// than the grid (a network evaluation per iteration) and exact where the grid interpolates: the
// accuracy reference, and the path of evaluation. Roots come out as the grid deformer's
// (DeformerRoots: dedup, choice by score), and the gradient flows back through the root into the
// MLP's parameters by implicit differentiation.
#include "geometry/deform/broyden_deformer.hpp"
#include "geometry/fields/skinning_field.hpp"

namespace ctrlavatar::geometry {

class MlpDeformer {
 public:
  MlpDeformer(ocl::Context& ctx, BroydenOptions options = {});
  const BroydenOptions& options() const { return options_; }

  // bones: J x 12 transforms of the pose; inverse_bones: their inverses; x_d: count x 3;
  // init_bones: count x inits joint indices (-1: unused). Fills `roots` (deduplicated).
  void solve(SkinningField& field, const ocl::Buffer<float>& bones, const ocl::Buffer<float>& inverse_bones,
             const ocl::Buffer<float>& x_d, size_t count, const ocl::Buffer<int>& init_bones, size_t inits,
             DeformerRoots& roots);
  void choose(const DeformerRoots& roots, const ocl::Buffer<float>& score, ocl::Buffer<float>& x,
              ocl::Buffer<int>& chosen) {
    grid_ops_.choose(roots, score, x, chosen);
  }
  // Adds dL/dtheta into the field's parameter gradients, from dL/dx_c at the chosen roots x_c.
  void backward(SkinningField& field, const ocl::Buffer<float>& bones, const ocl::Buffer<float>& x_c,
                const ocl::Buffer<int>& chosen, const ocl::Buffer<float>& grad_x, size_t count);

  // Field evaluations of the last solve (one per iteration until every row stopped), and the rows
  // they evaluated in all (only the active ones each time).
  int last_evaluations() const { return evaluations_; }
  size_t last_row_evaluations() const { return row_evaluations_; }

 private:
  ocl::Context& ctx_;
  BroydenOptions options_;
  const ocl::Program& program_;
  BroydenDeformer grid_ops_;  // dedup and choice, shared with the grid deformer
  nn::Tensor x_, xa_, xc_, d_w_;
  ocl::Buffer<float> x_prev_, g_prev_, jinv_, best_, best_norm_;
  ocl::Buffer<int> state_;
  ocl::Buffer<cl_uint> active_;
  int evaluations_ = 0;
  size_t row_evaluations_ = 0;
};

}  // namespace ctrlavatar::geometry
