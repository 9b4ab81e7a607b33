// Hierarchical softmax over a kinematic tree (nn/layers.cpp), as ../shared/spec/REFERENCE.md
// defines it for the skinning weights. Generic over the rig: the host passes, per joint j,
//   order[]        the joints root first, every parent before its children
//   child_start[j] .. child_start[j+1]  the range of children[] holding j's children
//   gate[j]        the logit of j's split (−1 for a leaf): a single child's own logit, else the
//                  root's own logit x_0 (root) or an extra logit (other branch points)
// With s_j = σ(scale·x_gate(j)) and q_c = softmax over j's children of scale·x_c (q = 1 for one child):
//   mass(root) = 1;  mass(c) = mass(j)·s_j·q_c;  w_j = mass(j)·(1 − s_j);  a leaf keeps w_j = mass(j).
// One work-item per point; the backward recomputes the forward and walks the tree in reverse.
#include "common.cl"

#ifndef NN_MAX_JOINTS
#define NN_MAX_JOINTS 128
#endif

inline float nn_hs_sigmoid(float z) {
  if (z >= 0.0f) return 1.0f / (1.0f + exp(-z));
  const float e = exp(z);
  return e / (1.0f + e);
}

// Fills mass[] (incoming mass per joint), s[] (split per joint) and q[] (share of each child).
inline void nn_hs_walk(__global const float* x, __global const int* order, __global const int* child_start,
                       __global const int* children, __global const int* gate, const uint J, const float scale,
                       float* mass, float* s, float* q) {
  mass[order[0]] = 1.0f;
  q[order[0]] = 1.0f;
  for (uint t = 0; t < J; ++t) {
    const int j = order[t];
    const int g = gate[j];
    const int c0 = child_start[j], c1 = child_start[j + 1];
    if (g < 0 || c1 == c0) {
      s[j] = 0.0f;
      continue;
    }
    const float sj = nn_hs_sigmoid(scale * x[g]);
    s[j] = sj;
    if (c1 - c0 == 1) {
      q[children[c0]] = 1.0f;
    } else {
      float mx = -INFINITY;
      for (int c = c0; c < c1; ++c) mx = fmax(mx, scale * x[children[c]]);
      float sum = 0.0f;
      for (int c = c0; c < c1; ++c) {
        const float e = exp(scale * x[children[c]] - mx);
        q[children[c]] = e;
        sum += e;
      }
      for (int c = c0; c < c1; ++c) q[children[c]] /= sum;
    }
    for (int c = c0; c < c1; ++c) mass[children[c]] = mass[j] * sj * q[children[c]];
  }
}

// Slabs 1..S-1 of logits are tangents t (∂x/∂input); their weights' tangents follow the walk in
// forward mode:  ds_j = scale·s_j(1 − s_j)·t_gate,  dq_c = scale·q_c·(t_c − Σ_c' q_c'·t_c') (0 for
// one child),  dm_c = dm_j·s_j·q_c + m_j·ds_j·q_c + m_j·s_j·dq_c,  dw_j = dm_j(1 − s_j) − m_j·ds_j.
__kernel void nn_hsoftmax_forward(__global const float* logits, __global float* w, const uint P, const uint J,
                                  const uint L, const uint slabs, const float scale, __global const int* order,
                                  __global const int* child_start, __global const int* children,
                                  __global const int* gate) {
  const uint p = get_global_id(0);
  if (p >= P) return;
  float mass[NN_MAX_JOINTS], s[NN_MAX_JOINTS], q[NN_MAX_JOINTS], dm[NN_MAX_JOINTS];
  nn_hs_walk(logits + (size_t)p * L, order, child_start, children, gate, J, scale, mass, s, q);
  for (uint j = 0; j < J; ++j) w[(size_t)p * J + j] = mass[j] * (1.0f - s[j]);
  for (uint k = 1; k < slabs; ++k) {
    __global const float* t = logits + ((size_t)k * P + p) * L;
    __global float* dw = w + ((size_t)k * P + p) * J;
    dm[order[0]] = 0.0f;
    for (uint i = 0; i < J; ++i) {
      const int j = order[i];
      const int g = gate[j];
      const int c0 = child_start[j], c1 = child_start[j + 1];
      if (g < 0 || c1 == c0) {
        dw[j] = dm[j];
        continue;
      }
      const float sj = s[j], mj = mass[j];
      const float dsj = scale * sj * (1.0f - sj) * t[g];
      dw[j] = dm[j] * (1.0f - sj) - mj * dsj;
      float qt = 0.0f;
      if (c1 - c0 > 1)
        for (int c = c0; c < c1; ++c) qt = fma(q[children[c]], t[children[c]], qt);
      for (int c = c0; c < c1; ++c) {
        const int ch = children[c];
        const float dq = c1 - c0 > 1 ? scale * q[ch] * (t[ch] - qt) : 0.0f;
        dm[ch] = dm[j] * sj * q[ch] + mj * dsj * q[ch] + mj * sj * dq;
      }
    }
  }
}

// Reverse walk (the vector–Jacobian product with adjoints W = ∂loss/∂w):
//   dm_j = W_j(1 − s_j) + Σ_c dm_c·s_j·q_c;  ds_j = −W_j·m_j + Σ_c dm_c·m_j·q_c;
//   dx_gate = scale·s_j(1 − s_j)·ds_j;  for several children dq_c = dm_c·m_j·s_j and
//   dx_c = scale·q_c·(dq_c − Σ_c' q_c'·dq_c'). Logits no joint uses get 0.
// With tangent slabs, w_k = J(x)·t_k, so the adjoint of t_k is the same product with W = W_k,
// and the adjoint of x gains D_{t_k}[J(x)ᵀ·W_k] (symmetry of second derivatives): the reverse
// walk is evaluated in dual numbers (value, derivative along t_k), float2 below.
inline float2 nn_d_mul(float2 a, float2 b) { return (float2)(a.x * b.x, fma(a.x, b.y, a.y * b.x)); }
inline float2 nn_d_div(float2 a, float2 b) { return (float2)(a.x / b.x, (a.y * b.x - a.x * b.y) / (b.x * b.x)); }
inline float2 nn_d_sigmoid(float2 z) {
  const float s = nn_hs_sigmoid(z.x);
  return (float2)(s, s * (1.0f - s) * z.y);
}

#ifndef NN_MAX_LOGITS
#define NN_MAX_LOGITS (2 * NN_MAX_JOINTS)
#endif

// out[l] (dual) = J(x)ᵀ·W and its derivative along t (t = 0: plain), W the adjoints of w.
inline void nn_hs_vjp_dual(__global const float* x, __global const float* t, const int has_t,
                           __global const float* W, __global const int* order, __global const int* child_start,
                           __global const int* children, __global const int* gate, const uint J, const uint L,
                           const float scale, float2* out) {
  float2 mass[NN_MAX_JOINTS], s[NN_MAX_JOINTS], q[NN_MAX_JOINTS], dm[NN_MAX_JOINTS];
  // The value walk in dual numbers.
  mass[order[0]] = (float2)(1.0f, 0.0f);
  for (uint i = 0; i < J; ++i) {
    const int j = order[i];
    const int g = gate[j];
    const int c0 = child_start[j], c1 = child_start[j + 1];
    if (g < 0 || c1 == c0) {
      s[j] = (float2)(0.0f);
      continue;
    }
    const float2 sj = nn_d_sigmoid(scale * (float2)(x[g], has_t ? t[g] : 0.0f));
    s[j] = sj;
    if (c1 - c0 == 1) {
      q[children[c0]] = (float2)(1.0f, 0.0f);
    } else {
      float mx = -INFINITY;
      for (int c = c0; c < c1; ++c) mx = fmax(mx, scale * x[children[c]]);
      float2 sum = (float2)(0.0f);
      for (int c = c0; c < c1; ++c) {
        const int ch = children[c];
        const float e = exp(scale * x[ch] - mx);
        q[ch] = (float2)(e, e * scale * (has_t ? t[ch] : 0.0f));
        sum += q[ch];
      }
      for (int c = c0; c < c1; ++c) q[children[c]] = nn_d_div(q[children[c]], sum);
    }
    for (int c = c0; c < c1; ++c) mass[children[c]] = nn_d_mul(nn_d_mul(mass[j], sj), q[children[c]]);
  }
  for (uint l = 0; l < L; ++l) out[l] = (float2)(0.0f);
  // The reverse walk (W has no tangent).
  for (int i = (int)J - 1; i >= 0; --i) {
    const int j = order[i];
    const int g = gate[j];
    const int c0 = child_start[j], c1 = child_start[j + 1];
    const float2 Wj = (float2)(W[j], 0.0f);
    if (g < 0 || c1 == c0) {
      dm[j] = Wj;
      continue;
    }
    const float2 sj = s[j], mj = mass[j];
    float2 dmj = nn_d_mul(Wj, (float2)(1.0f, 0.0f) - sj), dsj = -nn_d_mul(Wj, mj);
    for (int c = c0; c < c1; ++c) {
      const int ch = children[c];
      dmj += nn_d_mul(dm[ch], nn_d_mul(sj, q[ch]));
      dsj += nn_d_mul(dm[ch], nn_d_mul(mj, q[ch]));
    }
    dm[j] = dmj;
    out[g] = scale * nn_d_mul(nn_d_mul(sj, (float2)(1.0f, 0.0f) - sj), dsj);
    if (c1 - c0 > 1) {
      const float2 msj = nn_d_mul(mj, sj);
      float2 dot = (float2)(0.0f);
      for (int c = c0; c < c1; ++c) dot += nn_d_mul(q[children[c]], nn_d_mul(dm[children[c]], msj));
      for (int c = c0; c < c1; ++c) {
        const int ch = children[c];
        out[ch] = scale * nn_d_mul(q[ch], nn_d_mul(dm[ch], msj) - dot);
      }
    }
  }
}

// One work-item per point. Slab 0: dx = J(x)ᵀ·dw_0 + Σ_k D_{t_k}[J(x)ᵀ·dw_k]; slab k: dt_k = J(x)ᵀ·dw_k.
__kernel void nn_hsoftmax_backward(__global const float* logits, __global const float* dw, __global float* dx,
                                   const uint P, const uint J, const uint L, const uint slabs, const float scale,
                                   __global const int* order, __global const int* child_start,
                                   __global const int* children, __global const int* gate) {
  const uint p = get_global_id(0);
  if (p >= P) return;
  float2 out[NN_MAX_LOGITS];
  float acc[NN_MAX_LOGITS];
  __global const float* x = logits + (size_t)p * L;
  nn_hs_vjp_dual(x, x, 0, dw + (size_t)p * J, order, child_start, children, gate, J, L, scale, out);
  for (uint l = 0; l < L; ++l) acc[l] = out[l].x;
  for (uint k = 1; k < slabs; ++k) {
    nn_hs_vjp_dual(x, logits + ((size_t)k * P + p) * L, 1, dw + ((size_t)k * P + p) * J, order, child_start,
                   children, gate, J, L, scale, out);
    __global float* dt = dx + ((size_t)k * P + p) * L;
    for (uint l = 0; l < L; ++l) {
      dt[l] = out[l].x;
      acc[l] += out[l].y;
    }
  }
  for (uint l = 0; l < L; ++l) dx[(size_t)p * L + l] = acc[l];
}
