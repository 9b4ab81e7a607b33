// Pointwise activations with forward-mode tangents (nn/layers.cpp).
//
// A tensor holds S slabs of P×F: slab 0 is the primal z, slabs 1..S-1 are tangents t_k = ∂z/∂x_k.
// Forward:  y = f(z),  ty_k = f'(z)·t_k.
// Backward (reverse mode through both): dz = f'(z)·dy + Σ_k f''(z)·t_k·dty_k,  dt_k = f'(z)·dty_k.
// kind: 0 identity, 1 ReLU, 2 Softplus(β), 3 sigmoid, 4 tanh.
// Each work-item handles 8 consecutive elements in float8 (PoCL does not vectorise across
// work-items by itself), the last one the scalar tail; the math is branch-free per element.
#include "common.cl"
#include "nn_softplus.cl"

#define NN_ACT_IDENTITY 0
#define NN_ACT_RELU 1
#define NN_ACT_SOFTPLUS 2
#define NN_ACT_SIGMOID 3
#define NN_ACT_TANH 4

#ifdef NN_MUTATE_SOFTPLUS_SECOND
#define NN_SOFTPLUS_F2_FACTOR 1.0f  // test-only: drops the factor β of f''
#else
#define NN_SOFTPLUS_F2_FACTOR beta
#endif

// f, f' and f'' at z, for T = float and float8. Softplus and σ come from nn_softplus.cl (FMA-only
// exp and log1p, flushed below 1e-30 so no denormal enters; shared with the GEMM epilogues).
// Softplus(β): f = (max(βz, 0) + log1p(exp(−|βz|)))/β, f' = σ(βz), f'' = β·σ(βz)(1 − σ(βz)).
#define NN_DEFINE_ACT_EVAL(T)                                                                    \
  inline void nn_act_eval_##T(const int kind, const T z, const float beta, T* f, T* d1, T* d2) { \
    if (kind == NN_ACT_RELU) {                                                                   \
      const T one = (T)(1.0f) - step(z, (T)(0.0f)); /* 1 where z > 0 */                          \
      *f = one * z;                                                                              \
      *d1 = one;                                                                                 \
      *d2 = (T)(0.0f);                                                                           \
    } else if (kind == NN_ACT_SOFTPLUS) {                                                        \
      const T bz = beta * z;                                                                     \
      *f = nn_softplus_##T(z, beta);                                                              \
      const T s = nn_sigmoid_##T(bz);                                                            \
      *d1 = s;                                                                                   \
      *d2 = NN_SOFTPLUS_F2_FACTOR * s * ((T)(1.0f) - s);                                         \
    } else if (kind == NN_ACT_SIGMOID) {                                                         \
      const T s = nn_sigmoid_##T(z);                                                             \
      *f = s;                                                                                    \
      *d1 = s * ((T)(1.0f) - s);                                                                 \
      *d2 = *d1 * ((T)(1.0f) - 2.0f * s);                                                        \
    } else if (kind == NN_ACT_TANH) {                                                            \
      const T t = tanh(z);                                                                       \
      *f = t;                                                                                    \
      *d1 = (T)(1.0f) - t * t;                                                                   \
      *d2 = -2.0f * t * *d1;                                                                     \
    } else {                                                                                     \
      *f = z;                                                                                    \
      *d1 = (T)(1.0f);                                                                           \
      *d2 = (T)(0.0f);                                                                           \
    }                                                                                            \
  }

NN_DEFINE_ACT_EVAL(float)
NN_DEFINE_ACT_EVAL(float8)

// n = P·F primal elements; z and y hold `slabs` slabs of n. Launched over ceil(n/8) items.
__kernel void nn_activation_forward(__global const float* z, __global float* y, const uint n, const uint slabs,
                                    const int kind, const float beta) {
  const uint i0 = get_global_id(0) * 8;
  if (i0 >= n) return;
  if (i0 + 8 <= n) {
    float8 f, d1, d2;
    nn_act_eval_float8(kind, vload8(0, z + i0), beta, &f, &d1, &d2);
    vstore8(f, 0, y + i0);
    for (uint k = 1; k < slabs; ++k) vstore8(d1 * vload8(0, z + (size_t)k * n + i0), 0, y + (size_t)k * n + i0);
    return;
  }
  for (uint i = i0; i < n; ++i) {
    float f, d1, d2;
    nn_act_eval_float(kind, z[i], beta, &f, &d1, &d2);
    y[i] = f;
    for (uint k = 1; k < slabs; ++k) y[(size_t)k * n + i] = d1 * z[(size_t)k * n + i];
  }
}

__kernel void nn_activation_backward(__global const float* z, __global const float* dy, __global float* dz,
                                     const uint n, const uint slabs, const int kind, const float beta) {
  const uint i0 = get_global_id(0) * 8;
  if (i0 >= n) return;
  if (i0 + 8 <= n) {
    float8 f, d1, d2;
    nn_act_eval_float8(kind, vload8(0, z + i0), beta, &f, &d1, &d2);
    float8 d = d1 * vload8(0, dy + i0);
    for (uint k = 1; k < slabs; ++k) {
      const size_t j = (size_t)k * n + i0;
      const float8 g = vload8(0, dy + j);
      d = fma(d2 * vload8(0, z + j), g, d);
      vstore8(d1 * g, 0, dz + j);
    }
    vstore8(d, 0, dz + i0);
    return;
  }
  for (uint i = i0; i < n; ++i) {
    float f, d1, d2;
    nn_act_eval_float(kind, z[i], beta, &f, &d1, &d2);
    float d = d1 * dy[i];
    for (uint k = 1; k < slabs; ++k) {
      const size_t j = (size_t)k * n + i;
      d = fma(d2 * z[j], dy[j], d);
      dz[j] = d1 * dy[j];
    }
    dz[i] = d;
  }
}
