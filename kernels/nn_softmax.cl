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

// Reverse walk: dm_j = dw_j(1 − s_j) + Σ_c dm_c·s_j·q_c;  ds_j = −dw_j·m_j + Σ_c dm_c·m_j·q_c;
// dx_gate = scale·s_j(1 − s_j)·ds_j;  for several children dq_c = dm_c·m_j·s_j and
// dx_c = scale·q_c·(dq_c − Σ_c' q_c'·dq_c'). Logits no joint uses get 0.
__kernel void nn_hsoftmax_backward(__global const float* logits, __global const float* dw, __global float* dx,
                                   const uint P, const uint J, const uint L, const float scale,
                                   __global const int* order, __global const int* child_start,
                                   __global const int* children, __global const int* gate) {
  const uint p = get_global_id(0);
  if (p >= P) return;
  float mass[NN_MAX_JOINTS], s[NN_MAX_JOINTS], q[NN_MAX_JOINTS], dm[NN_MAX_JOINTS];
  __global const float* x = logits + (size_t)p * L;
  __global const float* d = dw + (size_t)p * J;
  __global float* out = dx + (size_t)p * L;
  nn_hs_walk(x, order, child_start, children, gate, J, scale, mass, s, q);
  for (uint l = 0; l < L; ++l) out[l] = 0.0f;
  for (int t = (int)J - 1; t >= 0; --t) {
    const int j = order[t];
    const int g = gate[j];
    const int c0 = child_start[j], c1 = child_start[j + 1];
    if (g < 0 || c1 == c0) {
      dm[j] = d[j];
      continue;
    }
    const float sj = s[j], mj = mass[j];
    float dmj = d[j] * (1.0f - sj), dsj = -d[j] * mj;
    for (int c = c0; c < c1; ++c) {
      const int ch = children[c];
      dmj = fma(dm[ch], sj * q[ch], dmj);
      dsj = fma(dm[ch], mj * q[ch], dsj);
    }
    dm[j] = dmj;
    out[g] = scale * sj * (1.0f - sj) * dsj;
    if (c1 - c0 > 1) {
      float dot = 0.0f;
      for (int c = c0; c < c1; ++c) dot = fma(q[children[c]], dm[children[c]] * mj * sj, dot);
      for (int c = c0; c < c1; ++c) {
        const int ch = children[c];
        out[ch] = scale * q[ch] * (dm[ch] * mj * sj - dot);
      }
    }
  }
}
