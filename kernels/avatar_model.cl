// The avatar model's own element-wise steps (geometry/avatar/avatar_model.cpp); everything else
// in the model is nn/ layers. The IDN's output x_o = x_c + s·f_delta (s = 0.1) acts on every slab
// alike (slab 0 the value, slabs 1..3 the tangents ∂/∂x_c: e_k + s·∂f_delta/∂x_k), so one axpy
// over the whole tensor is the forward of value and Jacobian; its backward is dL/df_delta = s·dL/dx_o
// (avatar_scale) and dL/dx_c = dL/dx_o + (the encoding path's gradient), an nn add.
#include "common.cl"

// out = a + s·b over n elements (all slabs).
__kernel void avatar_axpy(__global const float* a, __global const float* b, __global float* out, const float s,
                          const uint n) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  out[i] = fma(s, b[i], a[i]);
}

// out = s·b over n elements: the backward of the delta scale. The test-only mutation doubles it,
// so the model's gradient check must fail (tests/geometry/avatar/avatar_model_test.cpp).
__kernel void avatar_scale(__global const float* b, __global float* out, const float s, const uint n) {
  const uint i = get_global_id(0);
  if (i >= n) return;
#ifdef CTRLAVATAR_MUTATE_BACKWARD
  out[i] = 2.0f * s * b[i];
#else
  out[i] = s * b[i];
#endif
}

// out (S slabs of P × F) = the row (F values) in every point of slab 0, zeros in the tangent slabs:
// f_cond's output for one pose condition, which does not depend on x_c (AvatarModel::delta_forward).
__kernel void avatar_broadcast_row(__global const float* row, __global float* out, const uint F, const uint P,
                                   const uint n) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  out[i] = i < F * P ? row[i % F] : 0.0f;
}
