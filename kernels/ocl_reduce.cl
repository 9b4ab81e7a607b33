// Deterministic reductions of float arrays (no float atomics: PoCL has none).
//
// One pass: work-item g reduces the contiguous chunk [g*chunk, min(n, (g+1)*chunk)) into out[g].
// The partition depends only on n (chosen by host/ocl/reduce.cpp), never on the device, the
// work-group size or the number of threads, so the result is bit-identical across runs and
// thread counts. Sums use Kahan compensation in 16 float lanes, so the error stays near
// 2·eps·Σ|x| rather than growing with the chunk length. The host repeats passes until one
// value is left.
#include "common.cl"

#define REDUCE_OP_SUM 0
#define REDUCE_OP_SUM_SQUARES 1
#define REDUCE_OP_SUM_ABS 2

inline float16 reduce_map16(float16 v, const int op) {
  return op == REDUCE_OP_SUM_SQUARES ? v * v : (op == REDUCE_OP_SUM_ABS ? fabs(v) : v);
}
inline float reduce_map1(float v, const int op) {
  return op == REDUCE_OP_SUM_SQUARES ? v * v : (op == REDUCE_OP_SUM_ABS ? fabs(v) : v);
}

inline float kahan_chunk_sum(__global const float* x, ulong begin, ulong end, const int op) {
  float16 s = (float16)(0.0f), c = (float16)(0.0f);
  ulong i = begin;
  for (; i + 16 <= end; i += 16) {
    float16 y = reduce_map16(vload16(0, x + i), op) - c;
    float16 t = s + y;
    c = (t - s) - y;
    s = t;
  }
  // Fold the 16 lanes and the tail in a fixed order, still compensated.
  float total = 0.0f, comp = 0.0f;
  for (int l = 0; l < 16; ++l) {
    float lane_sum = ((float*)&s)[l] - ((float*)&c)[l];
    float y = lane_sum - comp;
    float t = total + y;
    comp = (t - total) - y;
    total = t;
  }
  for (; i < end; ++i) {
    float y = reduce_map1(x[i], op) - comp;
    float t = total + y;
    comp = (t - total) - y;
    total = t;
  }
  return total;
}

#define DEFINE_SUM_KERNEL(NAME, OP)                                                              \
  __kernel void NAME(__global const float* x, const ulong n, const ulong chunk, const uint groups, \
                     __global float* out) {                                                      \
    const uint g = get_global_id(0);                                                             \
    if (g >= groups) return;                                                                     \
    const ulong begin = (ulong)g * chunk;                                                        \
    const ulong end = min(n, begin + chunk);                                                     \
    out[g] = begin < end ? kahan_chunk_sum(x, begin, end, OP) : 0.0f;                            \
  }

DEFINE_SUM_KERNEL(reduce_sum_f32, REDUCE_OP_SUM)
DEFINE_SUM_KERNEL(reduce_sum_squares_f32, REDUCE_OP_SUM_SQUARES)
DEFINE_SUM_KERNEL(reduce_sum_abs_f32, REDUCE_OP_SUM_ABS)

// Max ignores NaN (fmax semantics); an empty chunk yields -INFINITY.
__kernel void reduce_max_f32(__global const float* x, const ulong n, const ulong chunk, const uint groups,
                             __global float* out) {
  const uint g = get_global_id(0);
  if (g >= groups) return;
  const ulong begin = (ulong)g * chunk;
  const ulong end = min(n, begin + chunk);
  float16 m = (float16)(-INFINITY);
  ulong i = begin;
  for (; i + 16 <= end; i += 16) m = fmax(m, vload16(0, x + i));
  float r = hmax16(m);
  for (; i < end; ++i) r = fmax(r, x[i]);
  out[g] = r;
}
