// The VGG16 feature extractor of the perceptual loss (render/vgg.hpp): input preparation, im2col /
// col2im around nn/'s GEMM for the 3×3 convolutions, ReLU and 2×2 max-pool, each with its
// backward to the input.
//
// Feature maps are B × H × W × C, row-major interleaved: element ((b·H + y)·W + x)·C + c; a pixel
// index p = (b·H + y)·W + x.
//
// Convolution (3×3, pad 1): y[p, o] = bias[o] + Σ_k col[p, k]·Wt[k, o] with k = (ky·3 + kx)·Cin + ci
// and col[p, k] = x[b, y + ky − 1, x + kx − 1, ci] (0 outside the image). Backward to the input:
// dcol = dz·W (the GEMM again), then col2im gathers, per input element, the taps that read it:
//   dx[b, y, x, ci] = Σ_{ky,kx} dcol[p(b, y − ky + 1, x − kx + 1), (ky·3 + kx)·Cin + ci]
// over output pixels inside the image, in ascending tap order (deterministic, no scatter).
// ReLU: y = max(z, 0); dz = dy·[y > 0]. Max-pool 2×2, stride 2, floor: y = max of the window,
// the first maximum in scan order gets the gradient (torch's rule), a dropped odd row/column 0.
// Preparation: optional 2×2 average (halving), then (x − mean_c)/std_c.
#include "common.cl"

// Test-only: -DCTRLAVATAR_MUTATE_BACKWARD=1 drops the last tap in col2im, so the gradient check
// can be shown to fail (tests/render/vgg_test.cpp).
#ifndef CTRLAVATAR_MUTATE_BACKWARD
#define CTRLAVATAR_MUTATE_BACKWARD 0
#endif

// out[b, y, x, c] = (v − mean[c])·inv_std[c], v = x[b, y, x, c] or, when halving, the mean of the
// 2×2 block at (2y, 2x). Ho, Wo are the output sizes (H/2, W/2 when halving).
__kernel void render_vgg_prepare(__global const float* x, const uint H, const uint W, const uint C, const uint Ho,
                                 const uint Wo, const uint halve, __constant float* mean, __constant float* inv_std,
                                 const uint n, __global float* out) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  const uint c = i % C, t = i / C;
  const uint xo = t % Wo, r = t / Wo;
  const uint yo = r % Ho, b = r / Ho;
  float v;
  if (halve) {
    const size_t i00 = (((size_t)b * H + 2 * yo) * W + 2 * xo) * C + c;
    const size_t row = (size_t)W * C;
    v = 0.25f * ((x[i00] + x[i00 + C]) + (x[i00 + row] + x[i00 + row + C]));
  } else {
    v = x[i];
  }
  out[i] = (v - mean[c]) * inv_std[c];
}

// dx[b, y, x, c] = (accumulate ? dx : 0) + inv_std[c]·(halve ? 0.25·dout[b, y/2, x/2, c] : dout[...]),
// 0 for a dropped odd row or column.
__kernel void render_vgg_prepare_backward(__global const float* dout, const uint H, const uint W, const uint C,
                                          const uint Ho, const uint Wo, const uint halve,
                                          __constant float* inv_std, const uint n, const uint accumulate,
                                          __global float* dx) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  const uint c = i % C, t = i / C;
  const uint x = t % W, r = t / W;
  const uint y = r % H, b = r / H;
  float g;
  if (halve) {
    const uint xo = x / 2, yo = y / 2;
    g = (xo < Wo && yo < Ho) ? 0.25f * inv_std[c] * dout[(((size_t)b * Ho + yo) * Wo + xo) * C + c] : 0.0f;
  } else {
    g = inv_std[c] * dout[i];
  }
  dx[i] = accumulate ? dx[i] + g : g;
}

// col[(p − p0)·K + k] for p in [p0, p0 + rows), K = 9·Cin; one work-item per element.
__kernel void render_vgg_im2col(__global const float* x, const uint H, const uint W, const uint Cin, const uint p0,
                                const uint n, __global float* col) {
  const uint e = get_global_id(0);
  if (e >= n) return;
  const uint K = 9 * Cin;
  const uint k = e % K, p = p0 + e / K;
  const uint tap = k / Cin, ci = k % Cin;
  const int xx = (int)(p % W) + (int)(tap % 3) - 1;
  const uint r = p / W;
  const int yy = (int)(r % H) + (int)(tap / 3) - 1;
  const uint b = r / H;
  col[e] = (xx >= 0 && yy >= 0 && xx < (int)W && yy < (int)H)
               ? x[(((size_t)b * H + (uint)yy) * W + (uint)xx) * Cin + ci]
               : 0.0f;
}

// dx[q, ci] += Σ over taps whose output pixel p lies in [p0, p0 + rows) of dcol[(p − p0)·K + tap·Cin + ci],
// for input pixels q in [q0, q0 + n/Cin). The caller zeroes dx and runs the chunks in order.
__kernel void render_vgg_col2im(__global const float* dcol, const uint H, const uint W, const uint Cin,
                                const uint p0, const uint rows, const uint q0, const uint n, __global float* dx) {
  const uint e = get_global_id(0);
  if (e >= n) return;
  const uint ci = e % Cin, q = q0 + e / Cin;
  const int x = (int)(q % W);
  const uint r = q / W;
  const int y = (int)(r % H);
  const uint b = r / H;
  const uint K = 9 * Cin;
  float acc = 0.0f;
#if CTRLAVATAR_MUTATE_BACKWARD
  for (int tap = 0; tap < 8; ++tap) {
#else
  for (int tap = 0; tap < 9; ++tap) {
#endif
    const int ox = x - (tap % 3) + 1, oy = y - (tap / 3) + 1;
    if (ox < 0 || oy < 0 || ox >= (int)W || oy >= (int)H) continue;
    const uint p = (b * H + (uint)oy) * W + (uint)ox;
    if (p < p0 || p >= p0 + rows) continue;
    acc += dcol[(size_t)(p - p0) * K + (uint)tap * Cin + ci];
  }
  const size_t i = (size_t)q * Cin + ci;
  dx[i] += acc;
}

// The same two kernels for Cin a multiple of 16 (every VGG16 layer but conv1_1): a work-item per
// (pixel, tap, 16 channels) in float16, 16× fewer work-items and index computations (PoCL does not
// vectorise across work-items). n counts float16 vectors; C16 = Cin/16.
__kernel void render_vgg_im2col16(__global const float* x, const uint H, const uint W, const uint C16,
                                  const uint p0, const uint n, __global float* col) {
  const uint e = get_global_id(0);
  if (e >= n) return;
  const uint v = e % C16, t = e / C16;
  const uint tap = t % 9, p = p0 + t / 9;
  const int xx = (int)(p % W) + (int)(tap % 3) - 1;
  const uint r = p / W;
  const int yy = (int)(r % H) + (int)(tap / 3) - 1;
  const uint b = r / H;
  float16 val = (float16)(0.0f);
  if (xx >= 0 && yy >= 0 && xx < (int)W && yy < (int)H)
    val = vload16((((size_t)b * H + (uint)yy) * W + (uint)xx) * C16 + v, x);
  vstore16(val, e, col);  // col row (p − p0)·9·C16 + tap·C16 + v, in vectors: exactly e
}

__kernel void render_vgg_col2im16(__global const float* dcol, const uint H, const uint W, const uint C16,
                                  const uint p0, const uint rows, const uint q0, const uint n, __global float* dx) {
  const uint e = get_global_id(0);
  if (e >= n) return;
  const uint v = e % C16, q = q0 + e / C16;
  const int x = (int)(q % W);
  const uint r = q / W;
  const int y = (int)(r % H);
  const uint b = r / H;
  float16 acc = (float16)(0.0f);
#if CTRLAVATAR_MUTATE_BACKWARD
  for (int tap = 0; tap < 8; ++tap) {
#else
  for (int tap = 0; tap < 9; ++tap) {
#endif
    const int ox = x - (tap % 3) + 1, oy = y - (tap / 3) + 1;
    if (ox < 0 || oy < 0 || ox >= (int)W || oy >= (int)H) continue;
    const uint p = (b * H + (uint)oy) * W + (uint)ox;
    if (p < p0 || p >= p0 + rows) continue;
    acc += vload16(((size_t)(p - p0) * 9 + (uint)tap) * C16 + v, dcol);
  }
  const size_t i = (size_t)q * C16 + v;
  vstore16(vload16(i, dx) + acc, i, dx);
}

// In place: z = max(z, 0), written so that a NaN (an element nobody wrote) stays NaN.
__kernel void render_vgg_relu(__global float* z, const uint n) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  const float v = z[i];
  z[i] = v < 0.0f ? 0.0f : v;
}

// In place: g = g·[y > 0] (the ReLU backward, from its output).
__kernel void render_vgg_relu_backward(__global float* g, __global const float* y, const uint n) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  g[i] = y[i] > 0.0f ? g[i] : 0.0f;
}

// The window's first maximum in scan order (0: (0,0), 1: (0,1), 2: (1,0), 3: (1,1)).
inline uint pool_argmax(__global const float* x, const size_t i00, const size_t C, const size_t row) {
  const size_t off[4] = {0, C, row, row + C};
  uint best = 0;
  float m = x[i00];
  for (uint d = 1; d < 4; ++d) {
    const float v = x[i00 + off[d]];
    if (v > m) {
      m = v;
      best = d;
    }
  }
  return best;
}

// y[b, yo, xo, c] = max of x over the 2×2 window at (2yo, 2xo); Ho = H/2, Wo = W/2.
__kernel void render_vgg_maxpool(__global const float* x, const uint H, const uint W, const uint C, const uint Ho,
                                 const uint Wo, const uint n, __global float* y) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  const uint c = i % C, t = i / C;
  const uint xo = t % Wo, r = t / Wo;
  const uint yo = r % Ho, b = r / Ho;
  const size_t i00 = (((size_t)b * H + 2 * yo) * W + 2 * xo) * C + c;
  const size_t row = (size_t)W * C;
  const uint d = pool_argmax(x, i00, C, row);
  y[i] = x[i00 + (d >> 1) * row + (d & 1) * C];
}

// dx[b, y, x, c] = dy[b, y/2, x/2, c] where (y, x) is its window's first maximum, else 0.
__kernel void render_vgg_maxpool_backward(__global const float* dy, __global const float* x, const uint H,
                                          const uint W, const uint C, const uint Ho, const uint Wo, const uint n,
                                          __global float* dx) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  const uint c = i % C, t = i / C;
  const uint xi = t % W, r = t / W;
  const uint yi = r % H, b = r / H;
  const uint xo = xi / 2, yo = yi / 2;
  float g = 0.0f;
  if (xo < Wo && yo < Ho) {
    const size_t i00 = (((size_t)b * H + 2 * yo) * W + 2 * xo) * C + c;
    const uint me = (yi - 2 * yo) * 2 + (xi - 2 * xo);
    if (pool_argmax(x, i00, C, (size_t)W * C) == me) g = dy[(((size_t)b * Ho + yo) * Wo + xo) * C + c];
  }
  dx[i] = g;
}
