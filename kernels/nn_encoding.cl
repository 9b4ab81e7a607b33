// NeRF frequency encoding (nn/layers.cpp), with forward-mode tangents.
//
// For a point with d inputs and L frequencies the output has d·(1 + 2L) features:
//   [x, sin(2⁰x), cos(2⁰x), …, sin(2^(L-1)x), cos(2^(L-1)x)]   (no π factor; each block has d)
// Feature c = b·d + j: block b = 0 is x_j; block 2l+1 is sin(2^l x_j); block 2l+2 is cos(2^l x_j).
// Tangent slabs (1..S-1): te = e'(x)·t. Backward: dx = Σ_c e'_c·de_c + Σ_k Σ_c e''_c·t_k·dte_kc,
// dt_k = Σ_c e'_c·dte_kc.
//
// A work-item owns one input j of 16 consecutive points, in float16 across the points: PoCL does
// not vectorise across work-items (../shared/spec/POCL.md), and one sin/cos per item and element
// ran at ~15 M/s (13 % of a colour-network training step). Points past P read point P−1 and are
// not stored.
#include "common.cl"

#define NN_ENC_W 16

// 16 values at p0 + i (i < 16), stride `stride`, clamped to the last valid point.
inline float16 nn_enc_gather(__global const float* base, const uint p0, const uint P, const uint stride) {
  float t[NN_ENC_W];
  for (uint i = 0; i < NN_ENC_W; ++i) t[i] = base[(size_t)min(p0 + i, P - 1) * stride];
  return vload16(0, t);
}

inline void nn_enc_scatter(__global float* base, const uint p0, const uint P, const uint stride, const float16 v) {
  float t[NN_ENC_W];
  vstore16(v, 0, t);
  for (uint i = 0; i < NN_ENC_W && p0 + i < P; ++i) base[(size_t)(p0 + i) * stride] = t[i];
}

// e, e', e'' of feature block b at x (b = 0: x itself; 2l+1: sin(2^l x); 2l+2: cos(2^l x)), from
// s = sin(2^l x), c = cos(2^l x).
inline void nn_enc_block(const uint b, const float16 x, const float16 s, const float16 c, float16* e, float16* d1,
                         float16* d2) {
  if (b == 0) {
    *e = x;
    *d1 = (float16)(1.0f);
    *d2 = (float16)(0.0f);
    return;
  }
  const float w = (float)(1u << ((b - 1) / 2));
  if (b & 1u) {
    *e = s;
    *d1 = w * c;
    *d2 = -w * w * s;
  } else {
    *e = c;
    *d1 = -w * s;
    *d2 = -w * w * c;
  }
}

// One work-item per (16 points, input j); launched over ceil(P/16)·d items.
__kernel void nn_frequency_forward(__global const float* x, __global float* y, const uint P, const uint d,
                                   const uint L, const uint slabs) {
  const uint gid = get_global_id(0);
  const uint F = d * (1 + 2 * L);
  if (gid >= ((P + NN_ENC_W - 1) / NN_ENC_W) * d) return;
  const uint p0 = (gid / d) * NN_ENC_W, j = gid % d;
  const float16 xv = nn_enc_gather(x + j, p0, P, d);
  float16 s = (float16)(0.0f), c = (float16)(0.0f);
  for (uint b = 0; b < 1 + 2 * L; ++b) {
    if (b & 1u) {
      const float16 wx = (float)(1u << ((b - 1) / 2)) * xv;
      s = sin(wx);
      c = cos(wx);
    }
    float16 e, d1, d2;
    nn_enc_block(b, xv, s, c, &e, &d1, &d2);
    nn_enc_scatter(y + b * d + j, p0, P, F, e);
    for (uint k = 1; k < slabs; ++k) {
      const float16 t = nn_enc_gather(x + (size_t)k * P * d + j, p0, P, d);
      nn_enc_scatter(y + (size_t)k * P * F + b * d + j, p0, P, F, d1 * t);
    }
  }
}

// One work-item per (16 points, input j): owns its sums over the 1 + 2L features it feeds, in
// ascending feature order.
__kernel void nn_frequency_backward(__global const float* x, __global const float* dy, __global float* dx,
                                    const uint P, const uint d, const uint L, const uint slabs) {
  const uint gid = get_global_id(0);
  if (gid >= ((P + NN_ENC_W - 1) / NN_ENC_W) * d) return;
  const uint p0 = (gid / d) * NN_ENC_W, j = gid % d;
  const uint F = d * (1 + 2 * L);
  const float16 xv = nn_enc_gather(x + j, p0, P, d);
  float16 acc = (float16)(0.0f);
  float16 s = (float16)(0.0f), c = (float16)(0.0f);
  for (uint b = 0; b < 1 + 2 * L; ++b) {
    if (b & 1u) {
      const float16 wx = (float)(1u << ((b - 1) / 2)) * xv;
      s = sin(wx);
      c = cos(wx);
    }
    float16 e, d1, d2;
    nn_enc_block(b, xv, s, c, &e, &d1, &d2);
    acc = fma(d1, nn_enc_gather(dy + b * d + j, p0, P, F), acc);
    for (uint k = 1; k < slabs; ++k) {
      const float16 t = nn_enc_gather(x + (size_t)k * P * d + j, p0, P, d);
      const float16 g = nn_enc_gather(dy + (size_t)k * P * F + b * d + j, p0, P, F);
      acc = fma(d2 * t, g, acc);
    }
  }
  nn_enc_scatter(dx + j, p0, P, d, acc);
  for (uint k = 1; k < slabs; ++k) {
    float16 t = (float16)(0.0f);
    for (uint b = 0; b < 1 + 2 * L; ++b) {
      if (b & 1u) {
        const float16 wx = (float)(1u << ((b - 1) / 2)) * xv;
        s = sin(wx);
        c = cos(wx);
      }
      float16 e, d1, d2;
      nn_enc_block(b, xv, s, c, &e, &d1, &d2);
      t = fma(d1, nn_enc_gather(dy + (size_t)k * P * F + b * d + j, p0, P, F), t);
    }
    nn_enc_scatter(dx + (size_t)k * P * d + j, p0, P, d, t);
  }
}
