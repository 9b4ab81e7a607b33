// Linear blend skinning with dense per-point weights, forward and backward side by side.
//
// Transforms are 3x4 row-major affine matrices, 12 floats per joint:
//   T = [r00 r01 r02 t0 | r10 r11 r12 t1 | r20 r21 r22 t2].
// Forward:  A_i = sum_j w_ij T_j,  y_i = A_i [x_i; 1].
// Backward: dL/dx_i = A_i[:, :3]^T g_i,   dL/dw_ij = g_i . (T_j [x_i; 1]),
//           dL/dT_j = sum_i w_ij g_i [x_i; 1]^T   (a reduction over points: per chunk, then over
//           chunks in a fixed order; no atomics).
#include "common.cl"

// Test-only: -DCTRLAVATAR_MUTATE_BACKWARD=1 breaks the point gradient, so the gradient check
// can be shown to fail (tests/geometry deformer tests).
#ifndef CTRLAVATAR_MUTATE_BACKWARD
#define CTRLAVATAR_MUTATE_BACKWARD 0
#endif

inline void blend_transform(__global const float* w_row, __global const float* T, const uint J, float a[12]) {
  for (int k = 0; k < 12; ++k) a[k] = 0.0f;
  for (uint j = 0; j < J; ++j) {
    const float wj = w_row[j];
    if (wj == 0.0f) continue;
    for (int k = 0; k < 12; ++k) a[k] = fma(wj, T[12 * j + k], a[k]);
  }
}

inline float3 apply_affine(const float a[12], const float3 p) {
  return (float3)(a[0] * p.x + a[1] * p.y + a[2] * p.z + a[3], a[4] * p.x + a[5] * p.y + a[6] * p.z + a[7],
                  a[8] * p.x + a[9] * p.y + a[10] * p.z + a[11]);
}

__kernel void lbs_forward(__global const float* x, __global const float* w, __global const float* T, const uint n,
                          const uint J, __global float* y) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  float a[12];
  blend_transform(w + (size_t)i * J, T, J, a);
  vstore3(apply_affine(a, vload3(i, x)), i, y);
}

// dL/dx and dL/dw for each point.
__kernel void lbs_backward_points(__global const float* g, __global const float* x, __global const float* w,
                                  __global const float* T, const uint n, const uint J, __global float* gx,
                                  __global float* gw) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  float a[12];
  blend_transform(w + (size_t)i * J, T, J, a);
  const float3 gi = vload3(i, g);
  const float3 p = vload3(i, x);
  float3 d = (float3)(a[0] * gi.x + a[4] * gi.y + a[8] * gi.z, a[1] * gi.x + a[5] * gi.y + a[9] * gi.z,
                      a[2] * gi.x + a[6] * gi.y + a[10] * gi.z);
#if CTRLAVATAR_MUTATE_BACKWARD
  d.x *= 1.01f;
#endif
  vstore3(d, i, gx);
  for (uint j = 0; j < J; ++j) {
    float tj[12];
    for (int k = 0; k < 12; ++k) tj[k] = T[12 * j + k];
    gw[(size_t)i * J + j] = dot(gi, apply_affine(tj, p));
  }
}

// Partial dL/dT over one chunk of points: work-item (c, j) writes partial[(c * J + j) * 12 + k].
__kernel void lbs_backward_transforms_partial(__global const float* g, __global const float* x,
                                              __global const float* w, const uint n, const uint J, const uint chunk,
                                              const uint chunks, __global float* partial) {
  const uint c = get_global_id(0);
  const uint j = get_global_id(1);
  if (c >= chunks || j >= J) return;
  float acc[12];
  for (int k = 0; k < 12; ++k) acc[k] = 0.0f;
  const uint end = min(n, (c + 1) * chunk);
  for (uint i = c * chunk; i < end; ++i) {
    const float wij = w[(size_t)i * J + j];
    if (wij == 0.0f) continue;
    const float3 gi = vload3(i, g) * wij;
    const float3 p = vload3(i, x);
    acc[0] += gi.x * p.x; acc[1] += gi.x * p.y; acc[2] += gi.x * p.z; acc[3] += gi.x;
    acc[4] += gi.y * p.x; acc[5] += gi.y * p.y; acc[6] += gi.y * p.z; acc[7] += gi.y;
    acc[8] += gi.z * p.x; acc[9] += gi.z * p.y; acc[10] += gi.z * p.z; acc[11] += gi.z;
  }
  for (int k = 0; k < 12; ++k) partial[((size_t)c * J + j) * 12 + k] = acc[k];
}

// out[e] = sum over c of partial[c * stride + e], in order of c (deterministic).
__kernel void sum_partials(__global const float* partial, const uint parts, const uint stride,
                           __global float* out) {
  const uint e = get_global_id(0);
  if (e >= stride) return;
  float s = 0.0f;
  for (uint c = 0; c < parts; ++c) s += partial[(size_t)c * stride + e];
  out[e] = s;
}
