// NeRF frequency encoding (nn/layers.cpp), with forward-mode tangents.
//
// For a point with d inputs and L frequencies the output has d·(1 + 2L) features:
//   [x, sin(2⁰x), cos(2⁰x), …, sin(2^(L-1)x), cos(2^(L-1)x)]   (no π factor; each block has d)
// Feature c = b·d + j: block b = 0 is x_j; block 2l+1 is sin(2^l x_j); block 2l+2 is cos(2^l x_j).
// Tangent slabs (1..S-1): te = e'(x)·t. Backward: dx = Σ_c e'_c·de_c + Σ_k Σ_c e''_c·t_k·dte_kc,
// dt_k = Σ_c e'_c·dte_kc.
#include "common.cl"

// e, e', e'' of feature block b at x.
inline float3 nn_freq_eval(const uint b, const float x) {
  if (b == 0) return (float3)(x, 1.0f, 0.0f);
  const uint l = (b - 1) / 2;
  const float w = (float)(1u << l);
  const float s = sin(w * x), c = cos(w * x);
  return (b & 1u) ? (float3)(s, w * c, -w * w * s) : (float3)(c, -w * s, -w * w * c);
}

// One work-item per output feature of a point (primal slab); P points, d inputs, L frequencies.
__kernel void nn_frequency_forward(__global const float* x, __global float* y, const uint P, const uint d,
                                   const uint L, const uint slabs) {
  const uint gid = get_global_id(0);
  const uint F = d * (1 + 2 * L);
  if (gid >= P * F) return;
  const uint p = gid / F, c = gid - p * F, b = c / d, j = c - b * d;
  const float3 e = nn_freq_eval(b, x[(size_t)p * d + j]);
  y[gid] = e.x;
  for (uint k = 1; k < slabs; ++k) y[(size_t)k * P * F + gid] = e.y * x[(size_t)k * P * d + (size_t)p * d + j];
}

// One work-item per input element (p, j): owns its sums over the 1 + 2L features it feeds.
__kernel void nn_frequency_backward(__global const float* x, __global const float* dy, __global float* dx,
                                    const uint P, const uint d, const uint L, const uint slabs) {
  const uint gid = get_global_id(0);
  if (gid >= P * d) return;
  const uint p = gid / d, j = gid - p * d;
  const uint F = d * (1 + 2 * L);
  const float xv = x[gid];
  float acc = 0.0f;
  for (uint b = 0; b < 1 + 2 * L; ++b) {
    const float3 e = nn_freq_eval(b, xv);
    const size_t c = (size_t)p * F + b * d + j;
    acc = fma(e.y, dy[c], acc);
    for (uint k = 1; k < slabs; ++k) acc = fma(e.z * x[(size_t)k * P * d + gid], dy[(size_t)k * P * F + c], acc);
  }
  dx[gid] = acc;
  for (uint k = 1; k < slabs; ++k) {
    float t = 0.0f;
    for (uint b = 0; b < 1 + 2 * L; ++b) {
      const float3 e = nn_freq_eval(b, xv);
      t = fma(e.y, dy[(size_t)k * P * F + (size_t)p * F + b * d + j], t);
    }
    dx[(size_t)k * P * d + gid] = t;
  }
}
