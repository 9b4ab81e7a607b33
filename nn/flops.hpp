#pragma once
// The FLOP convention of every nn/ benchmark (docs/performance.md, ## nn), per point:
//   a Linear layer in → out costs 2·in·out FLOPs forward (one multiply and one add per weight);
//   its backward costs twice that (input gradient 2·in·out, weight gradient 2·in·out);
//   elementwise work (bias, activations, encoding, skip concatenation) is counted apart, in
//   element operations, and not folded into GFLOP/s;
//   the optimizer (per parameter, not per point) is not counted.
// So forward = Σ 2·in·out and forward + backward = 3 × forward.
#include "nn/mlp.hpp"

namespace ctrlavatar::nn {

struct MlpFlops {
  double linear_forward = 0;  // Σ 2·in·out, FLOPs per point
  double elementwise = 0;     // forward element operations per point: bias + activation + encoding + concat
  double forward() const { return linear_forward; }
  double forward_backward() const { return 3.0 * linear_forward; }
};

inline MlpFlops mlp_flops(const MlpConfig& c) {
  MlpFlops f;
  const auto shapes = c.layer_shapes();
  for (size_t l = 0; l < shapes.size(); ++l) {
    const auto [in, out] = shapes[l];
    f.linear_forward += 2.0 * double(in) * double(out);
    f.elementwise += double(out);  // bias
    if (l + 1 < shapes.size() || c.output_activation != ActivationKind::Identity)
      f.elementwise += double(out);
    if (c.is_skip(l)) f.elementwise += double(in);  // concat and 1/√2
  }
  f.elementwise += double(c.input) * 2.0 * double(c.frequencies);  // sin, cos
  return f;
}

}  // namespace ctrlavatar::nn
