#pragma once
// Per-point inversion of forward skinning through the skinning grid (kernels/deform_skinning_grid.cl):
// for each deformed point x_d and each of its initial bones b, Broyden's method from
// x0 = T_b^-1 x_d on g(x) = A(x)[x; 1] - x_d; then duplicate roots are dropped, the best-scoring
// valid root is chosen, and the gradient flows back through the root by implicit
// differentiation: dL/dA = -(J^-T dL/dx_c) (d LBS / dA).
#include <vector>

#include "geometry/deform/skinning_grid.hpp"
#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"

namespace ctrlavatar::geometry {

struct BroydenOptions {
  int max_iterations = 10;             // Fast-SNARF; SNARF uses 50
  float converged = 1e-4f;             // |g| below this: a valid root (metres)
  float diverged = 0.5f;               // |g| at or above this: stop
  bool exact_initial_jacobian = true;  // else the inverse of the blended 3x3 part
  float duplicate_distance = 1e-4f;    // valid roots of one point closer than this are one root
  bool mutate_backward = false;        // test-only: a deliberately wrong implicit gradient
};

struct DeformerRoots {
  size_t count = 0, inits = 0;
  ocl::Buffer<float> x;         // count x inits x 3
  ocl::Buffer<float> residual;  // count x inits, |g| at the kept iterate
  ocl::Buffer<int> valid;       // count x inits
  ocl::Buffer<int> iterations;  // count x inits
};

// Inverse of each 3x4 affine transform (J x 12 in, J x 12 out), in double on the host.
std::vector<float> invert_affine12(const std::vector<float>& transforms);

class BroydenDeformer {
 public:
  BroydenDeformer(ocl::Context& ctx, BroydenOptions options = {});
  const BroydenOptions& options() const { return options_; }

  // x_d: count x 3; init_bones: count x inits joint indices (-1: unused slot);
  // inverse_bones: J x 12, the inverses of the bone transforms the grid was blended with.
  void solve(const SkinningGrid& grid, const ocl::Buffer<float>& x_d, size_t count,
             const ocl::Buffer<int>& init_bones, size_t inits, const ocl::Buffer<float>& inverse_bones,
             DeformerRoots& roots);
  // Drops valid roots closer than options().duplicate_distance to an earlier root of the point
  // (solve() does this; other solvers filling DeformerRoots call it themselves).
  void dedup(DeformerRoots& roots);
  // Per point, the valid root with the highest score (count x inits); chosen[i] = -1 if none.
  void choose(const DeformerRoots& roots, const ocl::Buffer<float>& score, ocl::Buffer<float>& x,
              ocl::Buffer<int>& chosen);
  // dL/dA (nodes x 12) from dL/dx_c (count x 3) at the chosen roots.
  void backward(const SkinningGrid& grid, const ocl::Buffer<float>& x, const ocl::Buffer<int>& chosen,
                const ocl::Buffer<float>& grad_x, size_t count, ocl::Buffer<float>& grad_grid);

 private:
  ocl::Context& ctx_;
  BroydenOptions options_;
  const ocl::Program& program_;
  ocl::Buffer<float> contrib_;
  ocl::Buffer<int> node_;
};

}  // namespace ctrlavatar::geometry
