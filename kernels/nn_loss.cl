// Losses (nn/loss.cpp): BCE-with-logits, MSE, L1, with optional per-point mask and weight.
//
// Over P points × F features, with w_p = weight_p·mask_p (1 where absent):
//   loss = scale · Σ_{p,f} w_p · ℓ(z_pf, y_pf),   scale = 1/N for a mean (N chosen by the host)
//   BCE: ℓ = max(z,0) − z·y + log1p(exp(−|z|)),  ℓ' = σ(z) − y
//   MSE: ℓ = (z − y)²,                            ℓ' = 2(z − y)
//   L1:  ℓ = |z − y|,                              ℓ' = sign(z − y)  (0 at z = y)
// The forward writes each term; the host sums them with the deterministic Reducer.
#include "common.cl"

#define NN_LOSS_BCE 0
#define NN_LOSS_MSE 1
#define NN_LOSS_L1 2

inline float nn_loss_sigmoid(float z) {
  if (z >= 0.0f) return 1.0f / (1.0f + exp(-z));
  const float e = exp(z);
  return e / (1.0f + e);
}

inline float nn_point_weight(__global const float* weight, __global const uchar* mask, const uint p,
                             const int has_weight, const int has_mask) {
  float w = has_weight ? weight[p] : 1.0f;
  if (has_mask && mask[p] == 0) w = 0.0f;
  return w;
}

__kernel void nn_loss_forward(__global const float* z, __global const float* y, __global const float* weight,
                              __global const uchar* mask, __global float* terms, const uint P, const uint F,
                              const int kind, const int has_weight, const int has_mask, const float scale) {
  const uint i = get_global_id(0);
  if (i >= P * F) return;
  const float w = nn_point_weight(weight, mask, i / F, has_weight, has_mask);
  const float a = z[i], b = y[i];
  float l;
  if (kind == NN_LOSS_BCE) l = fmax(a, 0.0f) - a * b + log1p(exp(-fabs(a)));
  else if (kind == NN_LOSS_MSE) l = (a - b) * (a - b);
  else l = fabs(a - b);
  terms[i] = w == 0.0f ? 0.0f : scale * w * l;
}

// dz = scale·w·ℓ'(z, y) (written, not accumulated).
__kernel void nn_loss_backward(__global const float* z, __global const float* y, __global const float* weight,
                               __global const uchar* mask, __global float* dz, const uint P, const uint F,
                               const int kind, const int has_weight, const int has_mask, const float scale) {
  const uint i = get_global_id(0);
  if (i >= P * F) return;
  const float w = nn_point_weight(weight, mask, i / F, has_weight, has_mask);
  const float a = z[i], b = y[i];
  float d;
  if (kind == NN_LOSS_BCE) d = nn_loss_sigmoid(a) - b;
  else if (kind == NN_LOSS_MSE) d = 2.0f * (a - b);
  else d = a > b ? 1.0f : (a < b ? -1.0f : 0.0f);
  dz[i] = scale * w * d;
}
