// The roofline: FMA throughput per vector width, and memory bandwidth (copy, triad).
// Build options: -DVEC=1|2|4|8|16 selects the vector type of the FMA kernel.
#include "common.cl"

#ifndef VEC
#define VEC 16
#endif
#if VEC == 1
typedef float realn;
#else
typedef CTRLAVATAR_CAT(float, VEC) realn;
#endif

// 8 independent FMA chains per work-item hide the FMA latency; the result is written so that
// the compiler cannot drop the loop. FLOPs per work-item: 2 · 8 · VEC · iters.
__kernel void fma_peak(__global float* out, const float a, const float b, const int iters) {
  const size_t gid = get_global_id(0);
  realn x0 = (realn)((float)gid * 1e-7f), x1 = x0 + (realn)(0.1f), x2 = x0 + (realn)(0.2f),
        x3 = x0 + (realn)(0.3f), x4 = x0 + (realn)(0.4f), x5 = x0 + (realn)(0.5f), x6 = x0 + (realn)(0.6f),
        x7 = x0 + (realn)(0.7f);
  const realn va = (realn)(a), vb = (realn)(b);
  for (int i = 0; i < iters; ++i) {
    x0 = fma(x0, va, vb);
    x1 = fma(x1, va, vb);
    x2 = fma(x2, va, vb);
    x3 = fma(x3, va, vb);
    x4 = fma(x4, va, vb);
    x5 = fma(x5, va, vb);
    x6 = fma(x6, va, vb);
    x7 = fma(x7, va, vb);
  }
  const realn s = ((x0 + x1) + (x2 + x3)) + ((x4 + x5) + (x6 + x7));
#if VEC == 1
  out[gid] = s;
#else
  float acc = 0.0f;
  for (int l = 0; l < VEC; ++l) acc += ((const float*)&s)[l];
  out[gid] = acc;
#endif
}

// dst = src, 16 floats per work-item (n16 = n / 16).
__kernel void stream_copy(__global const float16* src, __global float16* dst, const uint n16) {
  const uint i = get_global_id(0);
  if (i < n16) dst[i] = src[i];
}

// a = b + s · c, 16 floats per work-item.
__kernel void stream_triad(__global float16* a, __global const float16* b, __global const float16* c, const float s,
                           const uint n16) {
  const uint i = get_global_id(0);
  if (i < n16) a[i] = fma((float16)(s), c[i], b[i]);
}
