// The Broyden deformer with the skinning MLP in the loop (the accuracy reference to the grid):
// the host alternates a field evaluation (nn/: MLP + hierarchical softmax, with forward-mode
// tangents on the first step) and one `broyden_mlp_step` over the still-active (point, initial
// bone) rows only: the host lists them (`active`, m of them), `broyden_mlp_gather` packs their x
// into the field's input, and field row k belongs to row active[k]. Unused slots (no bone) and
// rows that converged or diverged cost nothing after the step that stopped them.
//
// Field layout (nn::Tensor): slab-major, slab 0 = weights (rows x J), slabs 1..3 = dw/dx, dw/dy,
// dw/dz (rows x J each) when present. LBS(x) = A(x) [x; 1] with A = sum_j w_j(x) T_j, so
//   J(x) = A[:, :3] + sum_j (T_j [x; 1]) (dw_j/dx)^T.
#include "common.cl"
#include "deform_small_linalg.cl"

#define ROW_ACTIVE 0
#define ROW_CONVERGED 1
#define ROW_STOPPED 2

inline void blend_rows(__global const float* w_row, __global const float* T, const uint J, float a[12]) {
  for (int e = 0; e < 12; ++e) a[e] = 0.0f;
  for (uint j = 0; j < J; ++j) {
    const float wj = w_row[j];
    if (wj == 0.0f) continue;
    for (int e = 0; e < 12; ++e) a[e] = fma(wj, T[12 * j + e], a[e]);
  }
}

// The exact Jacobian of LBS at p for row r (field with tangents, `rows` rows per slab).
inline void lbs_jacobian(__global const float* field, const uint rows, const uint r, __global const float* T,
                         const uint J, const float a[12], const float3 p, float Jm[9]) {
  for (int i = 0; i < 3; ++i)
    for (int m = 0; m < 3; ++m) Jm[3 * i + m] = a[4 * i + m];
  for (uint j = 0; j < J; ++j) {
    float tj[12];
    for (int e = 0; e < 12; ++e) tj[e] = T[12 * j + e];
    const float3 tp = affine3(tj, p);
    const float dx = field[((size_t)1 * rows + r) * J + j], dy = field[((size_t)2 * rows + r) * J + j],
                dz = field[((size_t)3 * rows + r) * J + j];
    Jm[0] += tp.x * dx; Jm[1] += tp.x * dy; Jm[2] += tp.x * dz;
    Jm[3] += tp.y * dx; Jm[4] += tp.y * dy; Jm[5] += tp.y * dz;
    Jm[6] += tp.z * dx; Jm[7] += tp.z * dy; Jm[8] += tp.z * dz;
  }
}

// x = T_b^-1 x_d for each row; rows without a bone (b < 0) are stopped from the start.
__kernel void broyden_mlp_init(__global const float* xd, __global const int* init_bones, __global const float* inv_bone,
                               const uint count, const uint inits, __global float* x, __global float* best,
                               __global float* best_norm, __global int* state, __global int* iterations) {
  const uint r = get_global_id(0);
  if (r >= count * inits) return;
  const float3 target = vload3(r / inits, xd);
  const int b = init_bones[r];
  float ib[12];
  for (int e = 0; e < 12; ++e) ib[e] = b >= 0 ? inv_bone[12 * b + e] : 0.0f;
  const float3 x0 = b >= 0 ? affine3(ib, target) : target;
  vstore3(x0, r, x);
  vstore3(x0, r, best);
  best_norm[r] = INFINITY;
  state[r] = b >= 0 ? ROW_ACTIVE : ROW_STOPPED;
  iterations[r] = 0;
}

// xa[k] = x[active[k]]: the active rows' iterates as the field's input.
__kernel void broyden_mlp_gather(__global const uint* active, __global const float* x, __global float* xa, const uint m) {
  const uint k = get_global_id(0);
  if (k >= m) return;
  vstore3(vload3(active[k], x), k, xa);
}

// One step for each of the m active rows r = active[k] (the field was evaluated at their x, field
// row k): evaluate g, keep the best iterate, stop on convergence or divergence, update J^-1, move x.
__kernel void broyden_mlp_step(__global const uint* active, const uint m, __global const float* xd,
                               __global const float* T, __global const float* field, const int first,
                               const int exact_init, const uint inits, const uint J, const float tol,
                               const float diverge, __global float* x, __global float* x_prev, __global float* g_prev,
                               __global float* Jinv_all, __global float* best, __global float* best_norm,
                               __global int* state, __global int* iterations) {
  const uint k = get_global_id(0);
  if (k >= m) return;
  const uint r = active[k];
  if (state[r] != ROW_ACTIVE) return;
  const float3 p = vload3(r, x);
  float a[12];
  blend_rows(field + (size_t)k * J, T, J, a);
  const float3 g = affine3(a, p) - vload3(r / inits, xd);
  const float n = length(g);
  float Jinv[9];
  if (first) {
    float Jm[9];
    if (exact_init) {
      lbs_jacobian(field, m, k, T, J, a, p, Jm);
    } else {
      for (int i = 0; i < 3; ++i)
        for (int m = 0; m < 3; ++m) Jm[3 * i + m] = a[4 * i + m];
    }
    if (!invert3(Jm, Jinv))
      for (int e = 0; e < 9; ++e) Jinv[e] = (e % 4 == 0) ? 1.0f : 0.0f;
  } else {
    for (int e = 0; e < 9; ++e) Jinv[e] = Jinv_all[9 * r + e];
    broyden_update(Jinv, p - vload3(r, x_prev), g - vload3(r, g_prev));
  }
  if (n < best_norm[r]) {
    best_norm[r] = n;
    vstore3(p, r, best);
  }
  if (best_norm[r] < tol) {
    state[r] = ROW_CONVERGED;
    return;
  }
  if (!(n < diverge)) {
    state[r] = ROW_STOPPED;
    return;
  }
  for (int e = 0; e < 9; ++e) Jinv_all[9 * r + e] = Jinv[e];
  vstore3(p, r, x_prev);
  vstore3(g, r, g_prev);
  vstore3(p - mat3_vec(Jinv, g), r, x);
  iterations[r] += 1;
}

// Roots in the deformer's common form (roots_dedup / roots_choose in deform_skinning_grid.cl).
__kernel void broyden_mlp_finish(__global const float* best, __global const float* best_norm, const uint rows,
                                 const float tol, __global float* roots, __global float* residual, __global int* valid) {
  const uint r = get_global_id(0);
  if (r >= rows) return;
  vstore3(vload3(r, best), r, roots);
  residual[r] = best_norm[r];
  valid[r] = best_norm[r] < tol;
}

// Implicit gradient through a root x (LBS(x; theta) = x_d) into the weights: v = -J^-T dL/dx and
// dL/dw_j = v . (T_j [x; 1]); the MLP's backward takes it to the parameters. Points without a
// root (chosen < 0) get zero.
__kernel void mlp_root_backward(__global const float* xc, __global const int* chosen, __global const float* field,
                                __global const float* T, __global const float* grad_x, const uint count, const uint J,
                                __global float* d_w) {
  const uint i = get_global_id(0);
  if (i >= count) return;
  const float3 p = vload3(i, xc);
  float a[12], Jm[9], Jinv[9];
  int ok = chosen[i] >= 0;
  float3 v = (float3)(0.0f);
  if (ok) {
    blend_rows(field + (size_t)i * J, T, J, a);
    lbs_jacobian(field, count, i, T, J, a, p, Jm);
    ok = invert3(Jm, Jinv);
#ifdef CTRLAVATAR_MUTATE_BACKWARD
    if (ok) v = -mat3_vec(Jinv, vload3(i, grad_x));  // the classic bug: J^-1 where J^-T belongs
#else
    if (ok) v = -mat3t_vec(Jinv, vload3(i, grad_x));
#endif
  }
  for (uint j = 0; j < J; ++j) {
    float tj[12];
    for (int e = 0; e < 12; ++e) tj[e] = T[12 * j + e];
    d_w[(size_t)i * J + j] = ok ? dot(v, affine3(tj, p)) : 0.0f;
  }
}
