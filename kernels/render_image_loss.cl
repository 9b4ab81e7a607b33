// Image losses of the texture stage (render/image_losses.hpp): L1 and SSIM, forward and backward.
//
// Images are float, a batch of B images each H×W×C row-major interleaved (the rasterizer's
// output): element i = ((b·H + y)·W + x)·C + c. n = B·H·W·C.
//
// L1:   L = (1/n) Σ_i |a_i − b_i|;   ∂L/∂a_i = sign(a_i − b_i)/n  (0 where equal).
//
// SSIM (the reference's pytorch-ssim): per channel, a normalised 11×11 Gaussian window G
// (σ 1.5, separable g⊗g) applied as a "same" correlation with zero padding of 5, so
//   μa = G∗a, μb = G∗b, σaa = G∗a² − μa², σbb = G∗b² − μb², σab = G∗(ab) − μa·μb,
//   S = (2μaμb + C1)(2σab + C2) / ((μa² + μb² + C1)(σaa + σbb + C2)),   SSIM = (1/n) Σ S.
// Backward: with A1 = 2μaμb + C1, A2 = 2σab + C2, B1 = μa² + μb² + C1, B2 = σaa + σbb + C2 and
// the moments ma = G∗a, maa = G∗a², mab = G∗(ab) as the independent variables,
//   ∂S/∂ma  = 2μb(A2 − A1)/(B1B2) − 2μa·S(1/B1 − 1/B2)
//   ∂S/∂maa = −S/B2
//   ∂S/∂mab = 2A1/(B1B2)
// and since G is symmetric and the padding is zero, ∂SSIM/∂a = (1/n)[G∗∂S/∂ma + 2a·G∗∂S/∂maa +
// b·G∗∂S/∂mab] with the same zero-padded blur. Both blurs run as a horizontal pass then a
// vertical pass, each output summed in a fixed tap order: deterministic, no atomics.
//
// The SSIM passes run 16 consecutive elements per work-item in float16 (PoCL does not vectorise
// across work-items): lane l is element i0 + l; a tap's 16 neighbours are contiguous (offset d·C
// along x, d·W·C along y), loaded with one vload16 where the whole vector is inside the buffer,
// lane by lane at the buffer's ends; lanes whose neighbour is outside the image (the zero padding,
// or another row/image) are masked to 0, so each lane computes exactly what a scalar work-item
// would. A vector may straddle rows and images: the masks are per lane.
#include "common.cl"

// Test-only: -DCTRLAVATAR_MUTATE_BACKWARD=1 drops the factor 2 of the a² moment's chain rule, so
// the gradient check can be shown to fail (tests/render/image_losses_test.cpp).
#ifndef CTRLAVATAR_MUTATE_BACKWARD
#define CTRLAVATAR_MUTATE_BACKWARD 0
#endif

#define SSIM_R 5  // window radius: 11 taps

// d_i = a_i − b_i (its sum of absolute values is n·L1).
__kernel void render_l1_diff(__global const float* a, __global const float* b, const uint n, __global float* d) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  d[i] = a[i] - b[i];
}

// grad_i = (accumulate ? grad_i : 0) + scale·sign(a_i − b_i).
__kernel void render_l1_backward(__global const float* a, __global const float* b, const uint n, const float scale,
                                 const uint accumulate, __global float* grad) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  const float d = a[i] - b[i];
  float g = d > 0.0f ? scale : (d < 0.0f ? -scale : 0.0f);
#if CTRLAVATAR_MUTATE_BACKWARD
  g *= 0.5f;
#endif
  grad[i] = accumulate ? grad[i] + g : g;
}


// Lane l of a vector of 16 elements starting at i0: its flat index.
inline int16 lane_index(const uint i0) {
  return (int16)((int)i0) + (int16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
}

// v[l] = mask[l] ? p[j0 + l] : 0 (mask lanes are 0 or −1); j0 may lie outside [0, n).
inline float16 masked_load16(__global const float* p, const long j0, const int16 mask, const uint n) {
  float16 v;
  if (j0 >= 0 && j0 + 16 <= (long)n) {
    v = vload16(0, p + j0);
  } else {  // the first or last vector of the buffer: lane by lane, inside only
    float t[16];
    for (int l = 0; l < 16; ++l) {
      const long j = j0 + l;
      t[l] = (j >= 0 && j < (long)n) ? p[j] : 0.0f;
    }
    v = vload16(0, t);
  }
  return select((float16)(0.0f), v, mask);
}

// Stores the lanes of v whose element is < n.
inline void store16(float16 v, __global float* p, const uint i0, const uint n) {
  if (i0 + 16 <= n) {
    vstore16(v, 0, p + i0);
  } else {
    float t[16];
    vstore16(v, 0, t);
    for (uint l = 0; i0 + l < n; ++l) p[i0 + l] = t[l];
  }
}

// Horizontal pass of the five moments: h[k·n + i] = Σ_dx g[dx]·m_k(x + dx), zero outside the row;
// m = (a, b, a², b², ab). One work-item per 16 elements.
__kernel void render_ssim_hblur(__global const float* a, __global const float* b, const uint W, const uint C,
                                const uint n, __constant float* g, __global float* h) {
  const uint i0 = get_global_id(0) * 16;
  if (i0 >= n) return;
  const int16 idx = lane_index(i0);
  const int16 x = (idx / (int)C) % (int)W;
  const int16 inside = idx < (int)n;
  float16 s0 = 0.0f, s1 = 0.0f, s2 = 0.0f, s3 = 0.0f, s4 = 0.0f;
  for (int d = -SSIM_R; d <= SSIM_R; ++d) {
    const int16 m = inside & (x + d >= 0) & (x + d < (int)W);
    const long j0 = (long)i0 + d * (long)C;
    const float16 u = masked_load16(a, j0, m, n), v = masked_load16(b, j0, m, n);
    const float w = g[d + SSIM_R];
    s0 = fma((float16)w, u, s0);
    s1 = fma((float16)w, v, s1);
    s2 = fma((float16)w, u * u, s2);
    s3 = fma((float16)w, v * v, s3);
    s4 = fma((float16)w, u * v, s4);
  }
  store16(s0, h, i0, n);
  store16(s1, h + n, i0, n);
  store16(s2, h + 2 * (size_t)n, i0, n);
  store16(s3, h + 3 * (size_t)n, i0, n);
  store16(s4, h + 4 * (size_t)n, i0, n);
}

// Vertical pass, then the SSIM map S[i] and (when want_coef) the three scaled derivatives
// coef[k·n + i] = scale·(∂S/∂ma, ∂S/∂maa, ∂S/∂mab) for the backward.
__kernel void render_ssim_vblur_map(__global const float* h, const uint H, const uint W, const uint C, const uint n,
                                    __constant float* g, const float C1, const float C2, const float scale,
                                    const uint want_coef, __global float* S, __global float* coef) {
  const uint i0 = get_global_id(0) * 16;
  if (i0 >= n) return;
  const int16 idx = lane_index(i0);
  const int16 y = (idx / (int)(C * W)) % (int)H;
  const int16 inside = idx < (int)n;
  const long row = (long)W * C;
  float16 m0 = 0.0f, m1 = 0.0f, m2 = 0.0f, m3 = 0.0f, m4 = 0.0f;
  for (int d = -SSIM_R; d <= SSIM_R; ++d) {
    const int16 m = inside & (y + d >= 0) & (y + d < (int)H);
    const long j0 = (long)i0 + d * row;
    const float16 w = (float16)(g[d + SSIM_R]);
    m0 = fma(w, masked_load16(h, j0, m, n), m0);
    m1 = fma(w, masked_load16(h + n, j0, m, n), m1);
    m2 = fma(w, masked_load16(h + 2 * (size_t)n, j0, m, n), m2);
    m3 = fma(w, masked_load16(h + 3 * (size_t)n, j0, m, n), m3);
    m4 = fma(w, masked_load16(h + 4 * (size_t)n, j0, m, n), m4);
  }
  const float16 mua = m0, mub = m1;
  const float16 A1 = 2.0f * mua * mub + C1;
  const float16 A2 = 2.0f * (m4 - mua * mub) + C2;
  const float16 B1 = mua * mua + mub * mub + C1;
  const float16 B2 = (m2 - mua * mua) + (m3 - mub * mub) + C2;
  const float16 inv = 1.0f / (B1 * B2);
  const float16 sv = A1 * A2 * inv;
  store16(sv, S, i0, n);
  if (!want_coef) return;
  store16(scale * (2.0f * mub * (A2 - A1) * inv - 2.0f * mua * sv * (1.0f / B1 - 1.0f / B2)), coef, i0, n);
  store16(scale * (-sv / B2), coef + n, i0, n);
  store16(scale * (2.0f * A1 * inv), coef + 2 * (size_t)n, i0, n);
}

// Horizontal pass of the three derivative maps: h3[k·n + i] = Σ_dx g[dx]·coef_k(x + dx).
__kernel void render_ssim_hblur3(__global const float* coef, const uint W, const uint C, const uint n,
                                 __constant float* g, __global float* h3) {
  const uint i0 = get_global_id(0) * 16;
  if (i0 >= n) return;
  const int16 idx = lane_index(i0);
  const int16 x = (idx / (int)C) % (int)W;
  const int16 inside = idx < (int)n;
  float16 s0 = 0.0f, s1 = 0.0f, s2 = 0.0f;
  for (int d = -SSIM_R; d <= SSIM_R; ++d) {
    const int16 m = inside & (x + d >= 0) & (x + d < (int)W);
    const long j0 = (long)i0 + d * (long)C;
    const float16 w = (float16)(g[d + SSIM_R]);
    s0 = fma(w, masked_load16(coef, j0, m, n), s0);
    s1 = fma(w, masked_load16(coef + n, j0, m, n), s1);
    s2 = fma(w, masked_load16(coef + 2 * (size_t)n, j0, m, n), s2);
  }
  store16(s0, h3, i0, n);
  store16(s1, h3 + n, i0, n);
  store16(s2, h3 + 2 * (size_t)n, i0, n);
}

// Vertical pass and the chain rule: grad_i = (accumulate ? grad_i : 0) + G∗c0 + 2a·G∗c1 + b·G∗c2.
__kernel void render_ssim_vblur_grad(__global const float* h3, __global const float* a, __global const float* b,
                                     const uint H, const uint W, const uint C, const uint n, __constant float* g,
                                     const uint accumulate, __global float* grad) {
  const uint i0 = get_global_id(0) * 16;
  if (i0 >= n) return;
  const int16 idx = lane_index(i0);
  const int16 y = (idx / (int)(C * W)) % (int)H;
  const int16 inside = idx < (int)n;
  const long row = (long)W * C;
  float16 s0 = 0.0f, s1 = 0.0f, s2 = 0.0f;
  for (int d = -SSIM_R; d <= SSIM_R; ++d) {
    const int16 m = inside & (y + d >= 0) & (y + d < (int)H);
    const long j0 = (long)i0 + d * row;
    const float16 w = (float16)(g[d + SSIM_R]);
    s0 = fma(w, masked_load16(h3, j0, m, n), s0);
    s1 = fma(w, masked_load16(h3 + n, j0, m, n), s1);
    s2 = fma(w, masked_load16(h3 + 2 * (size_t)n, j0, m, n), s2);
  }
#if CTRLAVATAR_MUTATE_BACKWARD
  const float two = 1.0f;
#else
  const float two = 2.0f;
#endif
  float16 r = s0 + two * masked_load16(a, i0, inside, n) * s1 + masked_load16(b, i0, inside, n) * s2;
  if (accumulate) r += masked_load16(grad, i0, inside, n);
  store16(r, grad, i0, n);
}
