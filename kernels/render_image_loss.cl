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

// Horizontal pass of the five moments: h[k·n + i] = Σ_dx g[dx]·m_k(x + dx), zero outside the row;
// m = (a, b, a², b², ab).
__kernel void render_ssim_hblur(__global const float* a, __global const float* b, const uint W, const uint C,
                                const uint n, __constant float* g, __global float* h) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  const int x = (int)((i / C) % W);
  float s0 = 0.0f, s1 = 0.0f, s2 = 0.0f, s3 = 0.0f, s4 = 0.0f;
  for (int d = -SSIM_R; d <= SSIM_R; ++d) {
    const int xx = x + d;
    if (xx < 0 || xx >= (int)W) continue;
    const int j = (int)i + d * (int)C;
    const float w = g[d + SSIM_R], u = a[j], v = b[j];
    s0 = fma(w, u, s0);
    s1 = fma(w, v, s1);
    s2 = fma(w, u * u, s2);
    s3 = fma(w, v * v, s3);
    s4 = fma(w, u * v, s4);
  }
  h[i] = s0;
  h[n + i] = s1;
  h[2 * n + i] = s2;
  h[3 * n + i] = s3;
  h[4 * n + i] = s4;
}

// Vertical pass, then the SSIM map S[i] and (when coef is used) the three scaled derivatives
// coef[k·n + i] = scale·(∂S/∂ma, ∂S/∂maa, ∂S/∂mab) for the backward.
__kernel void render_ssim_vblur_map(__global const float* h, const uint H, const uint W, const uint C, const uint n,
                                    __constant float* g, const float C1, const float C2, const float scale,
                                    const uint want_coef, __global float* S, __global float* coef) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  const int y = (int)((i / (C * W)) % H);
  const int row = (int)(W * C);
  float m[5] = {0.0f, 0.0f, 0.0f, 0.0f, 0.0f};
  for (int d = -SSIM_R; d <= SSIM_R; ++d) {
    const int yy = y + d;
    if (yy < 0 || yy >= (int)H) continue;
    const int j = (int)i + d * row;
    const float w = g[d + SSIM_R];
    for (int k = 0; k < 5; ++k) m[k] = fma(w, h[k * n + j], m[k]);
  }
  const float mua = m[0], mub = m[1];
  const float A1 = 2.0f * mua * mub + C1;
  const float A2 = 2.0f * (m[4] - mua * mub) + C2;
  const float B1 = mua * mua + mub * mub + C1;
  const float B2 = (m[2] - mua * mua) + (m[3] - mub * mub) + C2;
  const float inv = 1.0f / (B1 * B2);
  const float s = A1 * A2 * inv;
  S[i] = s;
  if (!want_coef) return;
  coef[i] = scale * (2.0f * mub * (A2 - A1) * inv - 2.0f * mua * s * (1.0f / B1 - 1.0f / B2));
  coef[n + i] = scale * (-s / B2);
  coef[2 * n + i] = scale * (2.0f * A1 * inv);
}

// Horizontal pass of the three derivative maps: h3[k·n + i] = Σ_dx g[dx]·coef_k(x + dx).
__kernel void render_ssim_hblur3(__global const float* coef, const uint W, const uint C, const uint n,
                                 __constant float* g, __global float* h3) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  const int x = (int)((i / C) % W);
  float s0 = 0.0f, s1 = 0.0f, s2 = 0.0f;
  for (int d = -SSIM_R; d <= SSIM_R; ++d) {
    const int xx = x + d;
    if (xx < 0 || xx >= (int)W) continue;
    const int j = (int)i + d * (int)C;
    const float w = g[d + SSIM_R];
    s0 = fma(w, coef[j], s0);
    s1 = fma(w, coef[n + j], s1);
    s2 = fma(w, coef[2 * n + j], s2);
  }
  h3[i] = s0;
  h3[n + i] = s1;
  h3[2 * n + i] = s2;
}

// Vertical pass and the chain rule: grad_i = (accumulate ? grad_i : 0) + G∗c0 + 2a·G∗c1 + b·G∗c2.
__kernel void render_ssim_vblur_grad(__global const float* h3, __global const float* a, __global const float* b,
                                     const uint H, const uint W, const uint C, const uint n, __constant float* g,
                                     const uint accumulate, __global float* grad) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  const int y = (int)((i / (C * W)) % H);
  const int row = (int)(W * C);
  float s0 = 0.0f, s1 = 0.0f, s2 = 0.0f;
  for (int d = -SSIM_R; d <= SSIM_R; ++d) {
    const int yy = y + d;
    if (yy < 0 || yy >= (int)H) continue;
    const int j = (int)i + d * row;
    const float w = g[d + SSIM_R];
    s0 = fma(w, h3[j], s0);
    s1 = fma(w, h3[n + j], s1);
    s2 = fma(w, h3[2 * n + j], s2);
  }
#if CTRLAVATAR_MUTATE_BACKWARD
  const float two = 1.0f;
#else
  const float two = 2.0f;
#endif
  const float r = s0 + two * a[i] * s1 + b[i] * s2;
  grad[i] = accumulate ? grad[i] + r : r;
}
