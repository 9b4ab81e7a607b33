// Pointwise activations with forward-mode tangents (nn/layers.cpp).
//
// A tensor holds S slabs of P×F: slab 0 is the primal z, slabs 1..S-1 are tangents t_k = ∂z/∂x_k.
// Forward:  y = f(z),  ty_k = f'(z)·t_k.
// Backward (reverse mode through both): dz = f'(z)·dy + Σ_k f''(z)·t_k·dty_k,  dt_k = f'(z)·dty_k.
// kind: 0 identity, 1 ReLU, 2 Softplus(β), 3 sigmoid, 4 tanh.
#include "common.cl"

#define NN_ACT_IDENTITY 0
#define NN_ACT_RELU 1
#define NN_ACT_SOFTPLUS 2
#define NN_ACT_SIGMOID 3
#define NN_ACT_TANH 4

inline float nn_sigmoid(float z) {
  if (z >= 0.0f) return 1.0f / (1.0f + exp(-z));
  const float e = exp(z);
  return e / (1.0f + e);
}

// f, f' and f'' at z. Softplus(β): f = (max(βz,0) + log1p(exp(−|βz|)))/β, stable for any βz;
// f' = σ(βz), f'' = β·σ(βz)(1 − σ(βz)).
inline float3 nn_act_eval(const int kind, const float z, const float beta) {
  if (kind == NN_ACT_RELU) return z > 0.0f ? (float3)(z, 1.0f, 0.0f) : (float3)(0.0f);
  if (kind == NN_ACT_SOFTPLUS) {
    const float bz = beta * z;
    const float f = (fmax(bz, 0.0f) + log1p(exp(-fabs(bz)))) / beta;
    const float s = nn_sigmoid(bz);
#ifdef NN_MUTATE_SOFTPLUS_SECOND
    return (float3)(f, s, s * (1.0f - s));  // test-only: drops the factor β of f''
#else
    return (float3)(f, s, beta * s * (1.0f - s));
#endif
  }
  if (kind == NN_ACT_SIGMOID) {
    const float s = nn_sigmoid(z);
    const float d = s * (1.0f - s);
    return (float3)(s, d, d * (1.0f - 2.0f * s));
  }
  if (kind == NN_ACT_TANH) {
    const float t = tanh(z);
    const float d = 1.0f - t * t;
    return (float3)(t, d, -2.0f * t * d);
  }
  return (float3)(z, 1.0f, 0.0f);
}

// n = P·F primal elements; z and y hold `slabs` slabs of n.
__kernel void nn_activation_forward(__global const float* z, __global float* y, const uint n, const uint slabs,
                                    const int kind, const float beta) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  const float3 f = nn_act_eval(kind, z[i], beta);
  y[i] = f.x;
  for (uint k = 1; k < slabs; ++k) y[(size_t)k * n + i] = f.y * z[(size_t)k * n + i];
}

__kernel void nn_activation_backward(__global const float* z, __global const float* dy, __global float* dz,
                                     const uint n, const uint slabs, const int kind, const float beta) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  const float3 f = nn_act_eval(kind, z[i], beta);
  float d = f.y * dy[i];
  for (uint k = 1; k < slabs; ++k) {
    const size_t j = (size_t)k * n + i;
    d = fma(f.z * z[j], dy[j], d);
    dz[j] = f.y * dy[j];
  }
  dz[i] = d;
}
