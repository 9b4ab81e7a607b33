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
__kernel void nn_abt(__global const float* A, const uint a_off, __global const float* B, const uint b_off,
                     __global float* C, const uint c_off, const uint M, const uint N, const uint K,
                     __global const float* bias, const uint bias_off, const uint bias_rows, const int accumulate) {
  const uint gid = get_global_id(0);
  if (gid >= M * N) return;
  const uint m = gid / N, n = gid - m * N;
  float s = nn_dot(A + a_off + (size_t)m * K, B + b_off + (size_t)n * K, K);
  if (m < bias_rows) s += bias[bias_off + n];
  __global float* c = C + c_off + gid;
  *c = accumulate ? *c + s : s;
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
  float ss = 0.0f;
  for (uint i = 0; i < in; ++i) ss = fma(v[i], v[i], ss);
  const float scale = params[g_off + o] / sqrt(ss);
  for (uint i = 0; i < in; ++i) W[(size_t)o * in + i] = scale * v[i];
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
  float ss = 0.0f, s = 0.0f;
  for (uint i = 0; i < in; ++i) {
    ss = fma(v[i], v[i], ss);
    s = fma(d[i], v[i], s);
  }
  const float norm = sqrt(ss);
  const float g = params[g_off + o];
  grads[g_off + o] += s / norm;
  const float a = g / norm, c = s / ss;
  __global float* dv = grads + v_off + (size_t)o * in;
  for (uint i = 0; i < in; ++i) dv[i] += a * (d[i] - c * v[i]);
}
