// The fused forward of a narrow MLP (nn/fused_mlp.hpp): every layer of a chain of Linear layers
// with Softplus(β) between them, for 16 points per work-item, without writing an activation to
// global memory. For networks of width ≤ NN_FUSED_WIDTH (128) and no skip or encoding — the
// skinning field (3 → 5 × 128 → 59) and f_cond — whose inference is many small evaluations
// (Broyden steps, animation), where a layer-by-layer GEMM reads and writes every activation.
//
// Layout: the 16 points of a work-item run across the lanes of a float16, so a feature of all 16
// is one vector: h[f] (structure of arrays, in private memory: 2 × 128 × 64 B). Layer l maps
// in_l → out_l features with its transposed effective weights Wᵀ_l (in_l × out_l, packed one after
// another in `wt` from w_off[l]) and bias b_l (params[b_off[l] + j]):
//   z_j = b_j + Σ_i Wᵀ_l[i, j]·h_i,   h'_j = Softplus_β(z_j) (hidden layers; the last layer: z_j)
// Outputs go in blocks of B = NN_FUSED_BLOCK (8, or 4 on AVX2): per input i one vector load of h_i
// and B broadcast scalars of row i of Wᵀ feed B FMAs; the last block moves left to end at out_l
// (out_l ≥ 8 ≥ B; the overlapped outputs
// are computed twice with the same bits). The sum over i runs in ascending order, as in nn_gemm:
// the result differs from the layer-by-layer path only by that path's blocking (within 1e-6).
// Softplus is nn_softplus.cl's, the same as the unfused path's.
#include "common.cl"
#include "nn_softplus.cl"

#ifndef NN_FUSED_WIDTH
#define NN_FUSED_WIDTH 128
#endif
// Outputs per block (accumulators): 8 on AVX-512 (16 of its 32 zmm registers), 4 on AVX2, where
// 8 float16 accumulators alone would fill its 16 ymm registers (nn/fused_mlp.cpp chooses).
#ifndef NN_FUSED_BLOCK
#define NN_FUSED_BLOCK 8
#endif

__kernel void nn_mlp_fused_forward(__global const float* x, const uint P, const uint in0, __global const float* wt,
                                   __global const float* params, __global const uint* dims,
                                   __global const uint* w_off, __global const uint* b_off, const uint layers,
                                   const float beta, __global float* y) {
  const uint p0 = get_global_id(0) * 16;
  if (p0 >= P) return;
  float16 h[2][NN_FUSED_WIDTH];

  // Input: feature i of the 16 points (rows past P repeat row P − 1 and are not stored).
  for (uint i = 0; i < in0; ++i) {
    float t[16];
    for (uint l = 0; l < 16; ++l) t[l] = x[(size_t)min(p0 + l, P - 1) * in0 + i];
    h[0][i] = vload16(0, t);
  }

  uint cur = 0;
  for (uint layer = 0; layer < layers; ++layer) {
    const uint fin = dims[layer], fout = dims[layer + 1];
    __global const float* w = wt + w_off[layer];
    __global const float* b = params + b_off[layer];
    const int hidden = layer + 1 < layers;
    for (uint j = 0; j < fout; j += NN_FUSED_BLOCK) {
      const uint j0 = min(j, fout - NN_FUSED_BLOCK);  // the last block moves left
      float16 acc[NN_FUSED_BLOCK];
#pragma unroll
      for (int q = 0; q < NN_FUSED_BLOCK; ++q) acc[q] = (float16)(b[j0 + q]);
      __global const float* wr = w + j0;
      for (uint i = 0; i < fin; ++i) {
        const float16 hv = h[cur][i];
#pragma unroll
        for (int q = 0; q < NN_FUSED_BLOCK; ++q) acc[q] = fma((float16)(wr[q]), hv, acc[q]);
        wr += fout;
      }
#pragma unroll
      for (int q = 0; q < NN_FUSED_BLOCK; ++q)
        h[cur ^ 1][j0 + q] = hidden ? nn_softplus_float16(acc[q], beta) : acc[q];
    }
    cur ^= 1;
  }

  // Output: feature j of point p0 + l from lane l.
  const uint fo = dims[layers];
  const uint n = min(16u, P - p0);
  for (uint j = 0; j < fo; ++j) {
    float t[16];
    vstore16(h[cur][j], 0, t);
    for (uint l = 0; l < n; ++l) y[(size_t)(p0 + l) * fo + j] = t[l];
  }
}
