// The fast path of the linear layers (nn/gemm.hpp): a register-blocked GEMM whose vectors run
// across one contiguous operand row, and a deterministic split-K reduction for the weight
// gradient. Every product of a linear layer has the one shape
//
//   C[m, n] = (accumulate ? C[m, n] : 0) + Σ_k A(m, k) · B[b_off + k·N + n]  (+ bias[n], m < bias_rows)
//   A(m, k) = A[a_off + m·sam + k·sak]
//
//   forward          y  = x · Wᵀ     A = x  (sam = in, sak = 1),   B = Wᵀ (in × out)
//   input gradient   dx = dy · W     A = dy (sam = out, sak = 1),  B = W  (out × in)
//   weight gradient  dW = dyᵀ · x    A = dy (sam = 1, sak = out),  B = x  (rows × in), K = rows
//
// A work-item owns an RM × (16·VN) tile of C in RM·VN float16 accumulators (build options
// -DNN_RM, -DNN_VN). Per k it loads VN float16 of row k of B once and broadcasts RM scalars of A:
// 2·RM·VN FMAs per VN + RM loads, so the FMA units, not the loads, set the pace. PoCL does not
// vectorise across work-items (../shared/spec/POCL.md): the vectors are explicit.
// Tails: rows past M read row M−1 (valid memory) and are not stored; the column tile that crosses
// N moves left to end at N and stores only its new columns (N ≥ 16·VN), else it loads B
// element-wise with zeros past N and stores only n < N; any K.
// The sum over k runs in ascending order in one accumulator per element: deterministic.
// The k loop is written out in each kernel on purpose: as one inline function taking the
// accumulator array (and the row pointers) it compiled on PoCL 3.1 to a step 1.6–1.8× slower on
// the 256/512-wide nets (measured 2026-12-13, profiled steps), so the copies stay.
#include "common.cl"
#include "nn_softplus.cl"

#ifndef NN_RM
#define NN_RM 8
#endif
#ifndef NN_VN
#define NN_VN 2
#endif
#define NN_TN (16 * NN_VN)

// Optional fused epilogues (one slab): act 2, forward: z is stored in C and Softplus_β(z) in Y;
// act 3, input gradient: nn_gemm_gated_store below. The math is nn_softplus.cl's, the same as the
// unfused activation's.

// The input-gradient epilogue of a layer that follows a Softplus (act = 3), one slab: with
// g = gscale·acc (gscale = 1, or the skip's 1/√2),
//   column n < ga:  C[c_off + m·ga + n] = σ(β·G[m·ga + n])·g    (the Softplus backward; G = its z)
//   column n ≥ ga:  Y[m·(N − ga) + n − ga] = (y_accumulate ? Y : 0) + g   (the skip's encoded part)
// so a linear backward, the skip split and the activation backward are one pass.
inline void nn_gemm_gated_store(float16 acc[NN_RM][NN_VN], const uint m0, const uint n0, const uint shift,
                                const uint M, const uint N, __global float* C, const uint c_off,
                                __global const float* G, const uint ga, const float gscale, const float beta,
                                __global float* Y, const int y_accumulate) {
  const uint nb = N - ga;
  const int vector_gate = n0 + NN_TN <= ga && shift == 0;
#pragma unroll
  for (int r = 0; r < NN_RM; ++r) {
    const uint m = m0 + r;
    if (m >= M) break;
    if (vector_gate) {
#pragma unroll
      for (int v = 0; v < NN_VN; ++v) {
        const float16 d1 = nn_sigmoid_float16(beta * vload16(v, G + (size_t)m * ga + n0));
        vstore16(d1 * (gscale * acc[r][v]), v, C + c_off + (size_t)m * ga + n0);
      }
      continue;
    }
    float tmp[NN_TN];
#pragma unroll
    for (int v = 0; v < NN_VN; ++v) vstore16(gscale * acc[r][v], v, tmp);
    for (uint j = shift; j < NN_TN && n0 + j < N; ++j) {
      const uint n = n0 + j;
      if (n < ga) {
        C[c_off + (size_t)m * ga + n] = nn_sigmoid_float(beta * G[(size_t)m * ga + n]) * tmp[j];
      } else {
        __global float* y = Y + (size_t)m * nb + (n - ga);
        *y = y_accumulate ? *y + tmp[j] : tmp[j];
      }
    }
  }
}

__kernel void nn_gemm(__global const float* A, const uint a_off, const uint sam, const uint sak,
                      __global const float* B, const uint b_off, __global float* C, const uint c_off,
                      const uint M, const uint N, const uint K, __global const float* bias, const uint bias_off,
                      const uint bias_rows, const int accumulate, __global float* Y, const int act,
                      const float beta, __global const float* G, const uint ga, const float gscale,
                      const int y_accumulate) {
  const uint nt = (N + NN_TN - 1) / NN_TN;
  const uint gid = get_global_id(0);
  if (gid >= ((M + NN_RM - 1) / NN_RM) * nt) return;
  const uint m0 = (gid / nt) * NN_RM;
  uint n0 = (gid % nt) * NN_TN;
  // A last column tile that crosses N moves left to end at N (when N ≥ the tile width) and runs
  // the vector path; it stores only its columns ≥ `shift` (the others belong to the tile before).
  uint shift = 0;
  if (n0 + NN_TN > N && N >= NN_TN) {
    shift = n0 + NN_TN - N;
    n0 -= shift;
  }

  __global const float* a[NN_RM];
#pragma unroll
  for (int r = 0; r < NN_RM; ++r) a[r] = A + a_off + (size_t)min(m0 + r, M - 1) * sam;
  __global const float* b = B + b_off + n0;

  float16 acc[NN_RM][NN_VN];
#pragma unroll
  for (int r = 0; r < NN_RM; ++r)
#pragma unroll
    for (int v = 0; v < NN_VN; ++v) acc[r][v] = (float16)(0.0f);

  if (n0 + NN_TN <= N) {
    for (uint k = 0; k < K; ++k) {
      float16 bv[NN_VN];
#pragma unroll
      for (int v = 0; v < NN_VN; ++v) bv[v] = vload16(v, b + (size_t)k * N);
      const size_t ak = (size_t)k * sak;
#pragma unroll
      for (int r = 0; r < NN_RM; ++r) {
        const float16 s = (float16)(a[r][ak]);
#pragma unroll
        for (int v = 0; v < NN_VN; ++v) acc[r][v] = fma(s, bv[v], acc[r][v]);
      }
    }
  } else {
    const uint width = N - n0;  // < NN_TN
    for (uint k = 0; k < K; ++k) {
      float tmp[NN_TN];
      for (uint j = 0; j < NN_TN; ++j) tmp[j] = j < width ? b[(size_t)k * N + j] : 0.0f;
      float16 bv[NN_VN];
#pragma unroll
      for (int v = 0; v < NN_VN; ++v) bv[v] = vload16(v, tmp);
      const size_t ak = (size_t)k * sak;
#pragma unroll
      for (int r = 0; r < NN_RM; ++r) {
        const float16 s = (float16)(a[r][ak]);
#pragma unroll
        for (int v = 0; v < NN_VN; ++v) acc[r][v] = fma(s, bv[v], acc[r][v]);
      }
    }
  }

  if (act == 3) {
    nn_gemm_gated_store(acc, m0, n0, shift, M, N, C, c_off, G, ga, gscale, beta, Y, y_accumulate);
    return;
  }

  // Epilogue: bias, accumulate, store (and the fused activation).
  const int full = n0 + NN_TN <= N && shift == 0;
  float16 bvec[NN_VN];
#pragma unroll
  for (int v = 0; v < NN_VN; ++v) bvec[v] = (float16)(0.0f);
  if (bias_rows > 0) {
    if (n0 + NN_TN <= N) {
#pragma unroll
      for (int v = 0; v < NN_VN; ++v) bvec[v] = vload16(v, bias + bias_off + n0);
    } else {
      float tmp[NN_TN];
      for (uint j = 0; j < NN_TN; ++j) tmp[j] = n0 + j < N ? bias[bias_off + n0 + j] : 0.0f;
#pragma unroll
      for (int v = 0; v < NN_VN; ++v) bvec[v] = vload16(v, tmp);
    }
  }
#pragma unroll
  for (int r = 0; r < NN_RM; ++r) {
    const uint m = m0 + r;
    if (m >= M) break;
    __global float* c = C + c_off + (size_t)m * N + n0;
    __global float* y = Y + (size_t)m * N + n0;
    const int add_bias = m < bias_rows;
    if (full) {
#pragma unroll
      for (int v = 0; v < NN_VN; ++v) {
        float16 z = acc[r][v];
        if (add_bias) z += bvec[v];
        if (accumulate) z += vload16(v, c);
        vstore16(z, v, c);
        if (act == 2) vstore16(nn_softplus_float16(z, beta), v, y);
      }
    } else {
      float tmp[NN_TN];
#pragma unroll
      for (int v = 0; v < NN_VN; ++v) vstore16(add_bias ? acc[r][v] + bvec[v] : acc[r][v], v, tmp);
      for (uint j = shift; n0 + j < N; ++j) {
        const float z = accumulate ? c[j] + tmp[j] : tmp[j];
        c[j] = z;
        if (act == 2) y[j] = nn_softplus_float(z, beta);
      }
    }
  }
}

// The weight gradient, split over k. Launched 2-D: dimension 0 the tiles (rounded up to the
// work-group size), dimension 1 the chunks. Chunk c sums k in [c·len, min((c+1)·len, K)) into its
// own slab of `partial` (chunks × M × N); nn_gemm_reduce then adds the slabs in ascending order.
// K is the point count, so A and B are far larger than the caches: the work-group walks its chunk
// in blocks of `sub` rows with a barrier between blocks, so that all its tiles consume a block
// while it is in cache (PoCL runs the work-items of a group one after another between barriers).
// Items past the last tile compute on clamped indices (they must reach every barrier) and store
// nothing. With kb > 0 the tiles of the first column tile also sum A(m, k) over k < kb (the bias
// gradient, Σ over the primal rows of dy) into partial[chunks·M·N + chunk·M + m].
__kernel void nn_gemm_splitk(__global const float* A, const uint a_off, const uint sam, const uint sak,
                             __global const float* B, const uint b_off, __global float* partial, const uint M,
                             const uint N, const uint K, const uint len, const uint sub, const uint kb) {
  const uint nt = (N + NN_TN - 1) / NN_TN;
  const uint tiles = ((M + NN_RM - 1) / NN_RM) * nt;
  const uint tile_raw = get_global_id(0), chunk = get_global_id(1);
  const int valid = tile_raw < tiles;
  const uint tile = min(tile_raw, tiles - 1);
  const uint m0 = (tile / nt) * NN_RM;
  uint n0 = (tile % nt) * NN_TN;
  uint shift = 0;  // the last column tile moves left as in nn_gemm
  if (n0 + NN_TN > N && N >= NN_TN) {
    shift = n0 + NN_TN - N;
    n0 -= shift;
  }
  const uint k0 = min(chunk * len, K), k1 = min(k0 + len, K);

  __global const float* a[NN_RM];
#pragma unroll
  for (int r = 0; r < NN_RM; ++r) a[r] = A + a_off + (size_t)min(m0 + r, M - 1) * sam;
  __global const float* b = B + b_off + n0;
  const int full = n0 + NN_TN <= N;
  const uint width = N - n0;

  float16 acc[NN_RM][NN_VN];
#pragma unroll
  for (int r = 0; r < NN_RM; ++r)
#pragma unroll
    for (int v = 0; v < NN_VN; ++v) acc[r][v] = (float16)(0.0f);
  // The bias gradient Σ_{k < kb} A(m, k), fused: the tiles of the first column also sum their
  // rows of A over each block (in cache, just read), in ascending k.
  const int with_bias = kb > 0 && valid && tile % nt == 0;
  float bsum[NN_RM];
#pragma unroll
  for (int r = 0; r < NN_RM; ++r) bsum[r] = 0.0f;

  for (uint s = k0; s < k1; s += sub) {
    const uint e = min(s + sub, k1);
    if (with_bias) {
      const uint eb = min(e, kb);
      for (uint k = s; k < eb; ++k) {
        const size_t ak = (size_t)k * sak;
#pragma unroll
        for (int r = 0; r < NN_RM; ++r) bsum[r] += a[r][ak];
      }
    }
    if (full) {
      for (uint k = s; k < e; ++k) {
        float16 bv[NN_VN];
#pragma unroll
        for (int v = 0; v < NN_VN; ++v) bv[v] = vload16(v, b + (size_t)k * N);
        const size_t ak = (size_t)k * sak;
#pragma unroll
        for (int r = 0; r < NN_RM; ++r) {
          const float16 sc = (float16)(a[r][ak]);
#pragma unroll
          for (int v = 0; v < NN_VN; ++v) acc[r][v] = fma(sc, bv[v], acc[r][v]);
        }
      }
    } else {
      for (uint k = s; k < e; ++k) {
        float tmp[NN_TN];
        for (uint j = 0; j < NN_TN; ++j) tmp[j] = j < width ? b[(size_t)k * N + j] : 0.0f;
        float16 bv[NN_VN];
#pragma unroll
        for (int v = 0; v < NN_VN; ++v) bv[v] = vload16(v, tmp);
        const size_t ak = (size_t)k * sak;
#pragma unroll
        for (int r = 0; r < NN_RM; ++r) {
          const float16 sc = (float16)(a[r][ak]);
#pragma unroll
          for (int v = 0; v < NN_VN; ++v) acc[r][v] = fma(sc, bv[v], acc[r][v]);
        }
      }
    }
    barrier(CLK_LOCAL_MEM_FENCE);
  }

  if (!valid) return;
  if (with_bias) {
    __global float* pb = partial + (size_t)get_global_size(1) * M * N + (size_t)chunk * M;
#pragma unroll
    for (int r = 0; r < NN_RM; ++r)
      if (m0 + r < M) pb[m0 + r] = bsum[r];
  }
  __global float* p = partial + (size_t)chunk * M * N;
#pragma unroll
  for (int r = 0; r < NN_RM; ++r) {
    const uint m = m0 + r;
    if (m >= M) break;
    __global float* c = p + (size_t)m * N + n0;
    if (full && shift == 0) {
#pragma unroll
      for (int v = 0; v < NN_VN; ++v) vstore16(acc[r][v], v, c);
    } else {
      float tmp[NN_TN];
#pragma unroll
      for (int v = 0; v < NN_VN; ++v) vstore16(acc[r][v], v, tmp);
      for (uint j = shift; n0 + j < N; ++j) c[j] = tmp[j];
    }
  }
}

// The weight gradient on CPU devices, split over k with one work-item per chunk (launched with
// exactly `chunks` items, local size 1). Chunk c sums k in [c·len, min((c+1)·len, K)) into its own
// slab of `partial` (chunks × M × N), then nn_gemm_reduce adds the slabs in ascending order. The
// chunk is walked in blocks of `sub` rows, and every block is consumed by all tiles of C (rows of
// tiles outer, column tiles inner) while it sits in L2: a tile's accumulators are loaded from the
// slab, advanced over the block in ascending k, and stored back (2·RM·VN vector moves per
// sub·RM·VN FMAs). Within a chunk the same arithmetic in the same order as nn_gemm_splitk (the
// chunks differ: Gemm::split_chunked), without relying on how a device runs a work-group between
// barriers; on PoCL 1.05–1.29× faster per step (docs/performance.md). With kb > 0 the first column tile
// of each row tile also sums A(m, k) over k < kb into partial[chunks·M·N + chunk·M + m].
inline void nn_gemm_tile_load(float16 acc[NN_RM][NN_VN], __global const float* p, const uint m0, const uint n0,
                              const uint M, const uint N, const int zero) {
#pragma unroll
  for (int r = 0; r < NN_RM; ++r) {
    if (zero || m0 + r >= M) {
#pragma unroll
      for (int v = 0; v < NN_VN; ++v) acc[r][v] = (float16)(0.0f);
    } else if (n0 + NN_TN <= N) {
#pragma unroll
      for (int v = 0; v < NN_VN; ++v) acc[r][v] = vload16(v, p + (size_t)(m0 + r) * N + n0);
    } else {
      float tmp[NN_TN];
      for (uint j = 0; j < NN_TN; ++j) tmp[j] = n0 + j < N ? p[(size_t)(m0 + r) * N + n0 + j] : 0.0f;
#pragma unroll
      for (int v = 0; v < NN_VN; ++v) acc[r][v] = vload16(v, tmp);
    }
  }
}

inline void nn_gemm_tile_store(float16 acc[NN_RM][NN_VN], __global float* p, const uint m0, const uint n0,
                               const uint shift, const uint M, const uint N) {
#pragma unroll
  for (int r = 0; r < NN_RM; ++r) {
    const uint m = m0 + r;
    if (m >= M) break;
    __global float* c = p + (size_t)m * N + n0;
    if (n0 + NN_TN <= N && shift == 0) {
#pragma unroll
      for (int v = 0; v < NN_VN; ++v) vstore16(acc[r][v], v, c);
    } else {
      float tmp[NN_TN];
#pragma unroll
      for (int v = 0; v < NN_VN; ++v) vstore16(acc[r][v], v, tmp);
      for (uint j = shift; j < NN_TN && n0 + j < N; ++j) c[j] = tmp[j];
    }
  }
}

__kernel void nn_gemm_wgrad(__global const float* A, const uint a_off, const uint sam, const uint sak,
                            __global const float* B, const uint b_off, __global float* partial, const uint M,
                            const uint N, const uint K, const uint len, const uint sub, const uint kb,
                            const uint chunks) {
  const uint chunk = get_global_id(0);
  if (chunk >= chunks) return;
  const uint k0 = min(chunk * len, K), k1 = min(k0 + len, K);
  __global float* slab = partial + (size_t)chunk * M * N;
  __global float* bias_slab = partial + (size_t)chunks * M * N + (size_t)chunk * M;
  const uint nt = (N + NN_TN - 1) / NN_TN;

  for (uint s = k0; s < k1; s += sub) {
    const uint e = min(s + sub, k1);
    for (uint m0 = 0; m0 < M; m0 += NN_RM) {
      __global const float* a[NN_RM];
#pragma unroll
      for (int r = 0; r < NN_RM; ++r) a[r] = A + a_off + (size_t)min(m0 + r, M - 1) * sam;
      if (kb > 0) {  // the bias gradient of these rows over the block, in ascending k
        float bsum[NN_RM];
#pragma unroll
        for (int r = 0; r < NN_RM; ++r) bsum[r] = s == k0 || m0 + r >= M ? 0.0f : bias_slab[m0 + r];
        const uint eb = min(e, kb);
        for (uint k = s; k < eb; ++k) {
          const size_t ak = (size_t)k * sak;
#pragma unroll
          for (int r = 0; r < NN_RM; ++r) bsum[r] += a[r][ak];
        }
#pragma unroll
        for (int r = 0; r < NN_RM; ++r)
          if (m0 + r < M) bias_slab[m0 + r] = bsum[r];
      }
      for (uint t = 0; t < nt; ++t) {
        uint n0 = t * NN_TN, shift = 0;  // the last column tile moves left as in nn_gemm
        if (n0 + NN_TN > N && N >= NN_TN) {
          shift = n0 + NN_TN - N;
          n0 -= shift;
        }
        float16 acc[NN_RM][NN_VN];
        nn_gemm_tile_load(acc, slab, m0, n0, M, N, s == k0);
        __global const float* b = B + b_off + n0;
        if (n0 + NN_TN <= N) {
          for (uint k = s; k < e; ++k) {
            float16 bv[NN_VN];
#pragma unroll
            for (int v = 0; v < NN_VN; ++v) bv[v] = vload16(v, b + (size_t)k * N);
            const size_t ak = (size_t)k * sak;
#pragma unroll
            for (int r = 0; r < NN_RM; ++r) {
              const float16 sc = (float16)(a[r][ak]);
#pragma unroll
              for (int v = 0; v < NN_VN; ++v) acc[r][v] = fma(sc, bv[v], acc[r][v]);
            }
          }
        } else {
          const uint width = N - n0;  // N < the tile width
          for (uint k = s; k < e; ++k) {
            float tmp[NN_TN];
            for (uint j = 0; j < NN_TN; ++j) tmp[j] = j < width ? b[(size_t)k * N + j] : 0.0f;
            float16 bv[NN_VN];
#pragma unroll
            for (int v = 0; v < NN_VN; ++v) bv[v] = vload16(v, tmp);
            const size_t ak = (size_t)k * sak;
#pragma unroll
            for (int r = 0; r < NN_RM; ++r) {
              const float16 sc = (float16)(a[r][ak]);
#pragma unroll
              for (int v = 0; v < NN_VN; ++v) acc[r][v] = fma(sc, bv[v], acc[r][v]);
            }
          }
        }
        nn_gemm_tile_store(acc, slab, m0, n0, shift, M, N);
      }
    }
  }
}

// Column sums of a rows × N matrix over rows [0, rows), split like nn_gemm_splitk: chunk c
// writes partial[c·N + n] = Σ_{r in chunk} X[r·N + n]. One item per (chunk, column).
__kernel void nn_colsum_splitk(__global const float* X, __global float* partial, const uint rows, const uint N,
                               const uint len, const uint chunks) {
  const uint gid = get_global_id(0);
  if (gid >= N * chunks) return;
  const uint chunk = gid / N, n = gid - chunk * N;
  const uint r0 = chunk * len, r1 = min(r0 + len, rows);
  float s = 0.0f;
  for (uint r = r0; r < r1; ++r) s += X[(size_t)r * N + n];
  partial[gid] = s;
}

// out[off + i] = (accumulate ? out[off + i] : 0) + Σ_{c = 0..chunks−1} partial[c·n + i], in
// ascending c: the same bits on every run and every thread count. Eight elements per item.
__kernel void nn_gemm_reduce(__global const float* partial_base, const uint p_off, const uint chunks, const uint n,
                             __global float* out, const uint off, const int accumulate) {
  __global const float* partial = partial_base + p_off;
  const uint i0 = get_global_id(0) * 8;
  if (i0 >= n) return;
  if (i0 + 8 <= n) {
    float8 s = vload8(0, partial + i0);
    for (uint c = 1; c < chunks; ++c) s += vload8(0, partial + (size_t)c * n + i0);
    if (accumulate) s += vload8(0, out + off + i0);
    vstore8(s, 0, out + off + i0);
    return;
  }
  for (uint i = i0; i < n; ++i) {
    float s = partial[i];
    for (uint c = 1; c < chunks; ++c) s += partial[(size_t)c * n + i];
    out[off + i] = accumulate ? out[off + i] + s : s;
  }
}

// The bias of the CLBlast path: C[c_off + m·N + n] += bias[off + n] for m < rows.
__kernel void nn_add_bias(__global float* C, const uint c_off, const uint rows, const uint N,
                          __global const float* bias, const uint off) {
  const uint gid = get_global_id(0);
  if (gid >= rows * N) return;
  C[c_off + gid] += bias[off + gid % N];
}
