// The Fast-SNARF skinning grid and the Broyden deformer.
//
// Grid: nodes at lo + i/(n-1) * (hi - lo) per axis, node v = (iz * ny + iy) * nx + ix, each node
// holding a blended 3x4 transform A_v = sum_j W_vj T_j (12 floats, as in deform_lbs.cl). Lookups are
// trilinear, clamped to the box (the derivative is zero outside). The deformer inverts
// LBS_grid(x) = A(x) [x; 1] per point and per initial bone by Broyden's ("good") method.
#include "common.cl"
#include "deform_small_linalg.cl"

#ifndef CTRLAVATAR_MUTATE_BACKWARD
#define CTRLAVATAR_MUTATE_BACKWARD 0
#endif

typedef struct {
  int idx[8];    // node index of each corner
  float t[8];    // trilinear weight of each corner
  float dt[8][3];  // d t / d x
  int inside;
} GridCell;

inline GridCell grid_cell(const float3 x, const float4 lo, const float4 hi, const int4 n) {
  GridCell c;
  const float3 span = (float3)(hi.x - lo.x, hi.y - lo.y, hi.z - lo.z);
  const float3 scale = (float3)((float)(n.x - 1), (float)(n.y - 1), (float)(n.z - 1)) / span;
  float3 u = (x - (float3)(lo.x, lo.y, lo.z)) * scale;
  const float3 top = (float3)((float)(n.x - 1), (float)(n.y - 1), (float)(n.z - 1));
  c.inside = u.x >= 0.0f && u.y >= 0.0f && u.z >= 0.0f && u.x <= top.x && u.y <= top.y && u.z <= top.z;
  const float3 du = c.inside ? scale : (float3)(0.0f);  // clamped outside: no derivative
  u = clamp(u, (float3)(0.0f), top);
  const int ix = min((int)floor(u.x), n.x - 2), iy = min((int)floor(u.y), n.y - 2), iz = min((int)floor(u.z), n.z - 2);
  const float fx = u.x - (float)ix, fy = u.y - (float)iy, fz = u.z - (float)iz;
  for (int k = 0; k < 8; ++k) {
    const int cx = k & 1, cy = (k >> 1) & 1, cz = (k >> 2) & 1;
    const float wx = cx ? fx : 1.0f - fx, wy = cy ? fy : 1.0f - fy, wz = cz ? fz : 1.0f - fz;
    const float sx = cx ? 1.0f : -1.0f, sy = cy ? 1.0f : -1.0f, sz = cz ? 1.0f : -1.0f;
    c.idx[k] = ((iz + cz) * n.y + (iy + cy)) * n.x + (ix + cx);
    c.t[k] = wx * wy * wz;
    c.dt[k][0] = sx * wy * wz * du.x;
    c.dt[k][1] = wx * sy * wz * du.y;
    c.dt[k][2] = wx * wy * sz * du.z;
  }
  return c;
}

// A(x) and, when da is not null, dA/dx (3 x 12).
inline void grid_transform(__global const float* grid, const GridCell* c, float a[12], float da[3][12]) {
  for (int e = 0; e < 12; ++e) {
    a[e] = 0.0f;
    da[0][e] = da[1][e] = da[2][e] = 0.0f;
  }
  for (int k = 0; k < 8; ++k) {
    __global const float* g = grid + (size_t)c->idx[k] * 12;
    for (int e = 0; e < 12; ++e) {
      const float v = g[e];
      a[e] += c->t[k] * v;
      da[0][e] += c->dt[k][0] * v;
      da[1][e] += c->dt[k][1] * v;
      da[2][e] += c->dt[k][2] * v;
    }
  }
}

// y = A(x) [x; 1] and its Jacobian J (row-major 3x3): J = A[:, :3] + (dA/dx_m) [x; 1] per column m.
inline float3 grid_lbs_eval(__global const float* grid, const float3 x, const float4 lo, const float4 hi, const int4 n,
                            float J[9], int* inside) {
  const GridCell c = grid_cell(x, lo, hi, n);
  float a[12], da[3][12];
  grid_transform(grid, &c, a, da);
  for (int r = 0; r < 3; ++r)
    for (int m = 0; m < 3; ++m)
      J[3 * r + m] = a[4 * r + m] + da[m][4 * r] * x.x + da[m][4 * r + 1] * x.y + da[m][4 * r + 2] * x.z + da[m][4 * r + 3];
  *inside = c.inside;
  return affine3(a, x);
}

// ---- precompute: A_v = sum_j W_vj T_j, and its backward to W ----
__kernel void grid_blend_forward(__global const float* W, __global const float* T, const uint V, const uint J,
                                 __global float* grid) {
  const uint v = get_global_id(0);
  if (v >= V) return;
  float a[12];
  for (int e = 0; e < 12; ++e) a[e] = 0.0f;
  for (uint j = 0; j < J; ++j) {
    const float w = W[(size_t)v * J + j];
    if (w == 0.0f) continue;
    for (int e = 0; e < 12; ++e) a[e] = fma(w, T[12 * j + e], a[e]);
  }
  for (int e = 0; e < 12; ++e) grid[(size_t)v * 12 + e] = a[e];
}

// dL/dW_vj = sum_e dL/dA_v[e] T_j[e]
__kernel void grid_blend_backward(__global const float* grad_grid, __global const float* T, const uint V,
                                  const uint J, __global float* grad_W) {
  const uint v = get_global_id(0);
  if (v >= V) return;
  for (uint j = 0; j < J; ++j) {
    float s = 0.0f;
    for (int e = 0; e < 12; ++e) s = fma(grad_grid[(size_t)v * 12 + e], T[12 * j + e], s);
    grad_W[(size_t)v * J + j] = s;
  }
}

// ---- forward skinning through the grid ----
__kernel void grid_lbs_forward(__global const float* x, __global const float* grid, const float4 lo, const float4 hi,
                               const int4 n, const uint count, __global float* y) {
  const uint i = get_global_id(0);
  if (i >= count) return;
  float J[9];
  int inside;
  vstore3(grid_lbs_eval(grid, vload3(i, x), lo, hi, n, J, &inside), i, y);
}

// ---- Broyden: one work-item per (point, initial bone) ----
// x0 = inv_bone[b] x_d; J^-1 starts as the exact inverse Jacobian (exact_init) or the inverse of
// the blended 3x3 part; converged: |g| < tol; diverged: |g| >= diverge; the best iterate is kept.
__kernel void broyden_grid(__global const float* xd, __global const int* init_bones, __global const float* inv_bone,
                           __global const float* grid, const float4 lo, const float4 hi, const int4 n,
                           const uint count, const uint inits, const int max_iter, const float tol,
                           const float diverge, const int exact_init, __global float* roots,
                           __global float* residual, __global int* valid, __global int* iterations) {
  const uint gid = get_global_id(0);
  if (gid >= count * inits) return;
  const uint i = gid / inits;
  const int b = init_bones[gid];
  const float3 target = vload3(i, xd);
  if (b < 0) {
    vstore3(target, gid, roots);
    residual[gid] = INFINITY;
    valid[gid] = 0;
    iterations[gid] = 0;
    return;
  }
  float ib[12];
  for (int e = 0; e < 12; ++e) ib[e] = inv_bone[12 * b + e];
  float3 x = affine3(ib, target);
  float Jm[9], Jinv[9];
  int inside;
  float3 g = grid_lbs_eval(grid, x, lo, hi, n, Jm, &inside) - target;
  if (!exact_init) {  // the blended rotation part only
    const GridCell c = grid_cell(x, lo, hi, n);
    float a[12], da[3][12];
    grid_transform(grid, &c, a, da);
    const float r[9] = {a[0], a[1], a[2], a[4], a[5], a[6], a[8], a[9], a[10]};
    for (int e = 0; e < 9; ++e) Jm[e] = r[e];
  }
  if (!invert3(Jm, Jinv))
    for (int e = 0; e < 9; ++e) Jinv[e] = (e % 4 == 0) ? 1.0f : 0.0f;
  float3 best = x;
  float best_norm = length(g);
  int it = 0;
  for (; it < max_iter && best_norm >= tol; ++it) {
    const float3 dx = -mat3_vec(Jinv, g);
    const float3 x1 = x + dx;
    const float3 g1 = grid_lbs_eval(grid, x1, lo, hi, n, Jm, &inside) - target;
    const float n1 = length(g1);
    if (n1 < best_norm) {
      best_norm = n1;
      best = x1;
    }
    if (!(n1 < diverge)) break;
    broyden_update(Jinv, dx, g1 - g);
    x = x1;
    g = g1;
  }
  const GridCell c = grid_cell(best, lo, hi, n);
  vstore3(best, gid, roots);
  residual[gid] = best_norm;
  valid[gid] = best_norm < tol && c.inside;
  iterations[gid] = it;
}

// Per point: a valid root closer than `eps` to an earlier valid root of the same point is dropped.
__kernel void roots_dedup(__global const float* roots, __global int* valid, const uint count, const uint inits,
                          const float eps) {
  const uint i = get_global_id(0);
  if (i >= count) return;
  for (uint a = 0; a < inits; ++a) {
    if (!valid[i * inits + a]) continue;
    const float3 ra = vload3(i * inits + a, roots);
    for (uint b = a + 1; b < inits; ++b)
      if (valid[i * inits + b] && distance(ra, vload3(i * inits + b, roots)) < eps) valid[i * inits + b] = 0;
  }
}

// Per point: the valid root with the highest score (ties: the first); chosen = -1 when none is valid.
__kernel void roots_choose(__global const float* roots, __global const int* valid, __global const float* score,
                           const uint count, const uint inits, __global float* x, __global int* chosen) {
  const uint i = get_global_id(0);
  if (i >= count) return;
  int best = -1;
  float best_score = -INFINITY;
  for (uint a = 0; a < inits; ++a)
    if (valid[i * inits + a] && (best < 0 || score[i * inits + a] > best_score)) {
      best = (int)a;
      best_score = score[i * inits + a];
    }
  chosen[i] = best;
  vstore3(best >= 0 ? vload3(i * inits + (uint)best, roots) : (float3)(NAN), i, x);
}

// ---- implicit gradient through the root ----
// For a root x (LBS_grid(x; A) = x_d) and dL/dx = g: v = -J^-T g, and for each corner k of x's
// cell, dL/dA_k[r][e] = v_r t_k [x; 1]_e. Writes per-point contributions (count x 8 x 12) and their
// node indices (count x 8); a stable per-node gather (grid_gather_gradient) sums them in order.
__kernel void grid_root_backward(__global const float* x, __global const float* grad_x, __global const int* chosen,
                                 __global const float* grid, const float4 lo, const float4 hi, const int4 n,
                                 const uint count, __global float* contrib, __global int* node) {
  const uint i = get_global_id(0);
  if (i >= count) return;
  const float3 p = vload3(i, x);
  const int ok = chosen[i] >= 0;
  float J[9], Jinv[9];
  int inside;
  grid_lbs_eval(grid, ok ? p : (float3)(0.0f), lo, hi, n, J, &inside);
  const int invertible = ok && invert3(J, Jinv);
  const float3 g = vload3(i, grad_x);
  // v = -J^-T g
  float3 v = invertible ? -(float3)(Jinv[0] * g.x + Jinv[3] * g.y + Jinv[6] * g.z,
                                    Jinv[1] * g.x + Jinv[4] * g.y + Jinv[7] * g.z,
                                    Jinv[2] * g.x + Jinv[5] * g.y + Jinv[8] * g.z)
                        : (float3)(0.0f);
#if CTRLAVATAR_MUTATE_BACKWARD
  v.y *= 1.01f;
#endif
  const GridCell c = grid_cell(invertible ? p : (float3)(0.0f), lo, hi, n);
  const float ph[4] = {p.x, p.y, p.z, 1.0f};
  for (int k = 0; k < 8; ++k) {
    node[i * 8 + k] = invertible ? c.idx[k] : -1;
    for (int r = 0; r < 3; ++r)
      for (int e = 0; e < 4; ++e)
        contrib[((size_t)i * 8 + k) * 12 + 4 * r + e] = invertible ? ((float*)&v)[r] * c.t[k] * ph[e] : 0.0f;
  }
}

// grad[v] = sum of the contributions listed for node v (CSR: entries[offsets[v] .. offsets[v+1])),
// in list order: deterministic.
__kernel void grid_gather_gradient(__global const float* contrib, __global const int* offsets,
                                   __global const int* entries, const uint V, __global float* grad_grid) {
  const uint v = get_global_id(0);
  if (v >= V) return;
  float s[12];
  for (int e = 0; e < 12; ++e) s[e] = 0.0f;
  for (int q = offsets[v]; q < offsets[v + 1]; ++q)
    for (int e = 0; e < 12; ++e) s[e] += contrib[(size_t)entries[q] * 12 + e];
  for (int e = 0; e < 12; ++e) grad_grid[(size_t)v * 12 + e] = s[e];
}
