// Concatenation (and the skip connection cat(h, input)/√2) and the Hadamard product
// (nn/layers.cpp). Concatenation is linear, so its tangent slabs are just more rows.
#include "common.cl"

// y[r,:] = scale·[a[r,:], b[r,:]] over `rows` rows (all slabs): one work-item per row, `float16`
// copies with a scalar tail (one item per element, with its division by F, ran at 0.8 GB/s).
inline void nn_scaled_copy(__global const float* src, __global float* dst, const uint n, const float scale) {
  uint c = 0;
  for (; c + 16 <= n; c += 16) vstore16(scale * vload16(0, src + c), 0, dst + c);
  for (; c < n; ++c) dst[c] = scale * src[c];
}

__kernel void nn_concat_forward(__global const float* a, __global const float* b, __global float* y,
                                const uint rows, const uint fa, const uint fb, const float scale) {
  const uint r = get_global_id(0);
  if (r >= rows) return;
  __global float* yr = y + (size_t)r * (fa + fb);
  nn_scaled_copy(a + (size_t)r * fa, yr, fa, scale);
  nn_scaled_copy(b + (size_t)r * fb, yr + fa, fb, scale);
}

__kernel void nn_concat_backward(__global const float* dy, __global float* da, __global float* db,
                                 const uint rows, const uint fa, const uint fb, const float scale,
                                 const int accumulate_b) {
  const uint gid = get_global_id(0);
  const uint F = fa + fb;
  if (gid >= rows * F) return;
  const uint r = gid / F, c = gid - r * F;
  const float g = scale * dy[gid];
  if (c < fa) {
    da[(size_t)r * fa + c] = g;
  } else {
    __global float* t = db + (size_t)r * fb + (c - fa);
    *t = accumulate_b ? *t + g : g;
  }
}

// y = a ⊙ b; tangents ty_k = ta_k ⊙ b + a ⊙ tb_k. n = P·F primal elements.
__kernel void nn_hadamard_forward(__global const float* a, __global const float* b, __global float* y,
                                  const uint n, const uint slabs) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  const float a0 = a[i], b0 = b[i];
  y[i] = a0 * b0;
  for (uint k = 1; k < slabs; ++k) {
    const size_t j = (size_t)k * n + i;
    y[j] = fma(a[j], b0, a0 * b[j]);
  }
}

// da = dy ⊙ b + Σ_k dty_k ⊙ tb_k, db = dy ⊙ a + Σ_k dty_k ⊙ ta_k; dta_k = dty_k ⊙ b, dtb_k = dty_k ⊙ a.
__kernel void nn_hadamard_backward(__global const float* a, __global const float* b, __global const float* dy,
                                   __global float* da, __global float* db, const uint n, const uint slabs) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  const float a0 = a[i], b0 = b[i];
  float ga = dy[i] * b0, gb = dy[i] * a0;
  for (uint k = 1; k < slabs; ++k) {
    const size_t j = (size_t)k * n + i;
    ga = fma(dy[j], b[j], ga);
    gb = fma(dy[j], a[j], gb);
    da[j] = dy[j] * b0;
    db[j] = dy[j] * a0;
  }
  da[i] = ga;
  db[i] = gb;
}

// y += x (gradients of a tensor used twice, e.g. a network input that also feeds a skip).
__kernel void nn_add_inplace(__global float* y, __global const float* x, const uint n) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  y[i] += x[i];
}

// A value with unit tangents: y slab 0 = x (P×d); slab k (1..T) is e_{dims[k-1]} for every point,
// so a forward pass yields the Jacobian columns ∂out/∂x_{dims[k-1]}. dims holds T input indices.
__kernel void nn_unit_tangents(__global const float* x, __global float* y, __global const int* dims, const uint P,
                               const uint d, const uint T) {
  const uint gid = get_global_id(0);
  if (gid >= P * d) return;
  const uint j = gid % d;
  y[gid] = x[gid];
  for (uint k = 1; k <= T; ++k) y[(size_t)k * P * d + gid] = (dims[k - 1] == (int)j) ? 1.0f : 0.0f;
}

// Row-wise L2 normalisation (normals from gradients): y = x / max(‖x‖, eps) per row of F.
// Backward: for ‖x‖ > eps, dx = (dy − y·(y·dy)) / ‖x‖; else dx = dy / eps. One work-item per row.
__kernel void nn_normalize_forward(__global const float* x, __global float* y, const uint rows, const uint F,
                                   const float eps) {
  const uint r = get_global_id(0);
  if (r >= rows) return;
  __global const float* v = x + (size_t)r * F;
  float ss = 0.0f;
  for (uint f = 0; f < F; ++f) ss = fma(v[f], v[f], ss);
  const float inv = 1.0f / fmax(sqrt(ss), eps);
  for (uint f = 0; f < F; ++f) y[(size_t)r * F + f] = v[f] * inv;
}

__kernel void nn_normalize_backward(__global const float* x, __global const float* dy, __global float* dx,
                                    const uint rows, const uint F, const float eps) {
  const uint r = get_global_id(0);
  if (r >= rows) return;
  __global const float* v = x + (size_t)r * F;
  __global const float* g = dy + (size_t)r * F;
  float ss = 0.0f;
  for (uint f = 0; f < F; ++f) ss = fma(v[f], v[f], ss);
  const float norm = sqrt(ss);
  if (norm <= eps) {
    for (uint f = 0; f < F; ++f) dx[(size_t)r * F + f] = g[f] / eps;
    return;
  }
  const float inv = 1.0f / norm;
  float yg = 0.0f;
  for (uint f = 0; f < F; ++f) yg = fma(v[f] * inv, g[f], yg);
  for (uint f = 0; f < F; ++f) dx[(size_t)r * F + f] = (g[f] - v[f] * inv * yg) * inv;
}

// The Jacobian of a tangent pass, slab-major [k][p][f] (T slabs of P rows), as per-point rows
// [p][k·F + f] and back (to_rows = 0). One work-item per element.
__kernel void nn_slabs_rows(__global const float* in, __global float* out, const uint P, const uint T, const uint F,
                            const int to_rows) {
  const uint gid = get_global_id(0);
  if (gid >= P * T * F) return;
  const uint f = gid % F, kp = gid / F, p = kp % P, k = kp / P;  // gid indexes the slab-major layout
  const size_t rows_index = ((size_t)p * T + k) * F + f;
  if (to_rows) out[rows_index] = in[gid];
  else out[gid] = in[rows_index];
}
