// Linear layers and weight normalisation (nn/layers.cpp), forward and backward side by side.
//
// Every matrix product of a linear layer is one shape, C = A·Bᵀ (+ bias) (+ C):
//   forward         y[r,o]  = Σ_i x[r,i]  · W[o,i]   + b[o]     A = x,   B = W
//   input gradient  dx[r,i] = Σ_o dy[r,o] · Wᵀ[i,o]             A = dy,  B = Wᵀ
//   weight gradient dW[o,i] = Σ_r dyᵀ[o,r]· xᵀ[i,r]             A = dyᵀ, B = xᵀ
// so both operands are read contiguously along the summed index. Each work-item owns one element
// of C and sums in a fixed order: deterministic, no atomics.
#include "common.cl"

inline float nn_dot(__global const float* a, __global const float* b, const uint k) {
  float8 acc = (float8)(0.0f);
  uint i = 0;
  for (; i + 8 <= k; i += 8) acc = fma(vload8(0, a + i), vload8(0, b + i), acc);
  float4 s4 = acc.lo + acc.hi;
  float2 s2 = s4.lo + s4.hi;
  float s = s2.x + s2.y;
  for (; i < k; ++i) s = fma(a[i], b[i], s);
  return s;
}

// C[c_off + m·N + n] = (accumulate ? C : 0) + Σ_k A[a_off + m·K + k]·B[b_off + n·K + k]
//                      + (m < bias_rows ? bias[bias_off + n] : 0)
// Rows m ≥ bias_rows (the tangent slabs of a forward-mode pass) get no bias.
// A work-item owns a 2×4 tile of C (rows m0, m0+1; columns n0..n0+3), reusing each load of A
// for four columns and each load of B for two rows; rows and columns past the edge read a valid
// row (clamped) and are not stored. Launched over ceil(M/2)·ceil(N/4) items.
inline float nn_hsum8(float8 v) {
  float4 a = v.lo + v.hi;
  float2 b = a.lo + a.hi;
  return b.x + b.y;
}

__kernel void nn_abt(__global const float* A, const uint a_off, __global const float* B, const uint b_off,
                     __global float* C, const uint c_off, const uint M, const uint N, const uint K,
                     __global const float* bias, const uint bias_off, const uint bias_rows, const int accumulate) {
  const uint nb = (N + 3) / 4;
  const uint gid = get_global_id(0);
  if (gid >= ((M + 1) / 2) * nb) return;
  const uint m0 = (gid / nb) * 2, n0 = (gid % nb) * 4;
  __global const float* a0 = A + a_off + (size_t)m0 * K;
  __global const float* a1 = A + a_off + (size_t)min(m0 + 1, M - 1) * K;
  __global const float* b0 = B + b_off + (size_t)n0 * K;
  __global const float* b1 = B + b_off + (size_t)min(n0 + 1, N - 1) * K;
  __global const float* b2 = B + b_off + (size_t)min(n0 + 2, N - 1) * K;
  __global const float* b3 = B + b_off + (size_t)min(n0 + 3, N - 1) * K;
  float8 c00 = (float8)(0.0f), c01 = c00, c02 = c00, c03 = c00, c10 = c00, c11 = c00, c12 = c00, c13 = c00;
  uint k = 0;
  for (; k + 8 <= K; k += 8) {
    const float8 x0 = vload8(0, a0 + k), x1 = vload8(0, a1 + k);
    const float8 w0 = vload8(0, b0 + k), w1 = vload8(0, b1 + k), w2 = vload8(0, b2 + k), w3 = vload8(0, b3 + k);
    c00 = fma(x0, w0, c00);
    c01 = fma(x0, w1, c01);
    c02 = fma(x0, w2, c02);
    c03 = fma(x0, w3, c03);
    c10 = fma(x1, w0, c10);
    c11 = fma(x1, w1, c11);
    c12 = fma(x1, w2, c12);
    c13 = fma(x1, w3, c13);
  }
  float s[2][4] = {{nn_hsum8(c00), nn_hsum8(c01), nn_hsum8(c02), nn_hsum8(c03)},
                   {nn_hsum8(c10), nn_hsum8(c11), nn_hsum8(c12), nn_hsum8(c13)}};
  for (; k < K; ++k) {
    const float x0 = a0[k], x1 = a1[k];
    const float w0 = b0[k], w1 = b1[k], w2 = b2[k], w3 = b3[k];
    s[0][0] = fma(x0, w0, s[0][0]);
    s[0][1] = fma(x0, w1, s[0][1]);
    s[0][2] = fma(x0, w2, s[0][2]);
    s[0][3] = fma(x0, w3, s[0][3]);
    s[1][0] = fma(x1, w0, s[1][0]);
    s[1][1] = fma(x1, w1, s[1][1]);
    s[1][2] = fma(x1, w2, s[1][2]);
    s[1][3] = fma(x1, w3, s[1][3]);
  }
  for (uint r = 0; r < 2; ++r) {
    const uint m = m0 + r;
    if (m >= M) break;
    for (uint j = 0; j < 4; ++j) {
      const uint n = n0 + j;
      if (n >= N) break;
      float v = s[r][j];
      if (m < bias_rows) v += bias[bias_off + n];
      __global float* c = C + c_off + (size_t)m * N + n;
      *c = accumulate ? *c + v : v;
    }
  }
}

// dst[c·rows + r] = src[src_off + r·cols + c]
__kernel void nn_transpose(__global const float* src, const uint src_off, __global float* dst, const uint rows,
                           const uint cols) {
  const uint gid = get_global_id(0);
  if (gid >= rows * cols) return;
  const uint c = gid / rows, r = gid - c * rows;
  dst[gid] = src[src_off + (size_t)r * cols + c];
}

// Bias gradient: grads[off + o] += Σ_{r < rows} dyT[o·ld + r]   (dyT is the transposed output gradient)
__kernel void nn_row_sums(__global const float* dyT, const uint ld, const uint rows, __global float* grads,
                          const uint off, const uint n) {
  const uint o = get_global_id(0);
  if (o >= n) return;
  __global const float* p = dyT + (size_t)o * ld;
  float8 acc = (float8)(0.0f);
  uint r = 0;
  for (; r + 8 <= rows; r += 8) acc += vload8(0, p + r);
  float4 s4 = acc.lo + acc.hi;
  float2 s2 = s4.lo + s4.hi;
  float s = s2.x + s2.y;
  for (; r < rows; ++r) s += p[r];
  grads[off + o] += s;
}

// Weight normalisation, one work-item per output row o: W[o,:] = g[o] · v[o,:] / ‖v[o,:]‖.
__kernel void nn_weightnorm_forward(__global const float* params, const uint v_off, const uint g_off,
                                    __global float* W, const uint in, const uint out) {
  const uint o = get_global_id(0);
  if (o >= out) return;
  __global const float* v = params + v_off + (size_t)o * in;
  const float scale = params[g_off + o] / sqrt(nn_dot(v, v, in));
  __global float* w = W + (size_t)o * in;
  uint i = 0;
  for (; i + 8 <= in; i += 8) vstore8(scale * vload8(0, v + i), 0, w + i);
  for (; i < in; ++i) w[i] = scale * v[i];
}

// Backward of weight normalisation from dW (the gradient of the effective weights):
//   s = dW·v, ‖v‖ = n:  dg += s / n,  dv += (g/n)·(dW − (s/n²)·v)
__kernel void nn_weightnorm_backward(__global const float* params, const uint v_off, const uint g_off,
                                     __global const float* dW, __global float* grads, const uint in,
                                     const uint out) {
  const uint o = get_global_id(0);
  if (o >= out) return;
  __global const float* v = params + v_off + (size_t)o * in;
  __global const float* d = dW + (size_t)o * in;
  const float ss = nn_dot(v, v, in), s = nn_dot(d, v, in);
  const float norm = sqrt(ss);
  const float g = params[g_off + o];
  grads[g_off + o] += s / norm;
  const float a = g / norm, c = s / ss;
  __global float* dv = grads + v_off + (size_t)o * in;
  uint i = 0;
  for (; i + 8 <= in; i += 8)
    vstore8(vload8(0, dv + i) + a * (vload8(0, d + i) - c * vload8(0, v + i)), 0, dv + i);
  for (; i < in; ++i) dv[i] += a * (d[i] - c * v[i]);
}
