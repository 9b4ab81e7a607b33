// Posing by IDN⁻¹ (geometry/avatar/avatar_posing.hpp): the per-vertex steps between the IDN
// evaluations. D(x) = x + s·f_delta(x) is evaluated by nn/ layers (AvatarModel::delta_forward);
// here, per vertex, the delta's reach m ∈ [0, 1] (AvatarModel::delta_mask; 1 unless set) applied,
//   D_m(x) = x + m·(D(x) − x),   ∂D_m/∂x_k = e_k + m·(∂D/∂x_k − e_k),
// the round-trip residual r = D_m(x) − x_o and
//   posing_fixed_point: the test (converged ‖r‖ < tol; not contracting ‖r_k‖ > ρ‖r_{k−1}‖ → Newton)
//                       and the step x_{k+1} = x_k − r_k = x_o − s·f_delta(x_k), over the still-active
//                       vertices only (an index list; posing_gather3 compacts them);
//   posing_newton:      on the gathered non-contracting vertices, with the tangent slabs of D
//                       (columns ∂D/∂x_k), the step x ← x_best − λ·(∂D/∂x)⁻¹ r (3 × 3 by Cramer's
//                       rule), λ halved while the residual does not decrease below the best.
// Not differentiated: posing is inference (no backward).
#include "common.cl"

// Test-only: -DCTRLAVATAR_MUTATE_STEP=1 solves x − s·f_delta(x) = x_o (the delta's sign flipped), a
// wrong step whose own residual still converges: the float64 host check must catch it.
#ifndef CTRLAVATAR_MUTATE_STEP
#define CTRLAVATAR_MUTATE_STEP 0
#endif

// Vertex states (PosingStatus on the host maps CONVERGED → FixedPoint, NEWTON_CONVERGED → Newton,
// the others → NotConverged).
#define POSE_ACTIVE 0
#define POSE_CONVERGED 1
#define POSE_NEWTON 2
#define POSE_NEWTON_CONVERGED 3
#define POSE_FAILED 4

inline float3 round_trip(const float3 y, const float3 x, const float3 xo) {
#if CTRLAVATAR_MUTATE_STEP
  return (2.0f * x - y) - xo;
#else
  return y - xo;
#endif
}

inline float norm3(const float3 r) { return sqrt(r.x * r.x + r.y * r.y + r.z * r.z); }

// D_m(x) from D(x): the delta scaled by the vertex's reach m (m = 1 leaves D exactly as evaluated).
inline float3 masked(const float3 y, const float3 x, const float m) { return m == 1.0f ? y : x + m * (y - x); }

// One fixed-point pass over the m evaluated vertices after D was evaluated at x_e (m × 3, compact)
// into y: vertex i of the pass is vertex idx[i] of the chunk, whose state (x_c, x_prev, r_prev,
// status, err, err_ref) is indexed by the chunk. x_e and x_c are updated together, so a pass over
// fewer vertices (the still-active ones, gathered by posing_gather3) needs no scatter. Iteration
// k ≥ 0; the update at k = 0 is unconditional (x_1 is the reference's one step, its residual err_ref
// is measured at k = 1). At k == max_k an active vertex stops unconverged (no update after the last
// evaluation: the returned x_c always has a measured residual).
__kernel void posing_fixed_point(__global const uint* idx, __global const float* x_o, __global const float* mask,
                                 __global const float* y, __global float* x_e, __global float* x_c, __global float* x_prev,
                                 __global float* r_prev, __global int* status, __global float* err,
                                 __global float* err_ref, const int k, const int max_k, const float tol,
                                 const float rho, const uint m) {
  const uint i = get_global_id(0);
  if (i >= m) return;
  const uint v = idx[i];
  if (status[v] != POSE_ACTIVE) return;
  const float3 xo = vload3(v, x_o), x = vload3(i, x_e);
  const float3 r = round_trip(masked(vload3(i, y), x, mask[v]), x, xo);
  const float e = norm3(r);
  if (k == 1) err_ref[v] = e;
  err[v] = e;
  if (k >= 1) {
    if (e < tol) {
      status[v] = POSE_CONVERGED;
      return;
    }
    const float ep = r_prev[v];
    if (!(e <= rho * ep)) {  // not contracting, or not finite: Newton from the better of the two
      status[v] = POSE_NEWTON;
      if (!(e < ep)) {
        vstore3(vload3(v, x_prev), v, x_c);
        err[v] = ep;
      }
      return;
    }
  }
  if (k >= max_k) {
    status[v] = POSE_FAILED;
    return;
  }
  vstore3(x, v, x_prev);
  r_prev[v] = e;
  vstore3(x - r, i, x_e);
  vstore3(x - r, v, x_c);
}

// dst[i] = src[idx[i]] for 3-vectors: the still-active vertices' x_c into a smaller evaluation.
__kernel void posing_gather3(__global const uint* idx, __global const float* src, __global float* dst, const uint m) {
  const uint i = get_global_id(0);
  if (i >= m) return;
  vstore3(vload3(idx[i], src), i, dst);
}

// One Newton pass over m gathered vertices after D(x) and its tangents were evaluated into y
// (4 slabs of m × 3: D, ∂D/∂x, ∂D/∂y, ∂D/∂z), `mask` gathered with them. Evaluation `it` of at most
// max_it. x_best and r_best
// hold the best accepted iterate (the answer if the vertex fails), d the last Newton step, lambda
// its current fraction.
__kernel void posing_newton(__global const float* x_o, __global const float* mask, __global const float* y,
                            __global float* x,
                            __global float* x_best, __global float* d, __global float* r_best, __global float* lambda,
                            __global int* status, __global float* err, const int it, const int max_it, const float tol,
                            const uint m) {
  const uint i = get_global_id(0);
  if (i >= m) return;
  if (status[i] != POSE_NEWTON) return;
  const float3 xi = vload3(i, x), xo = vload3(i, x_o);
  const float mi = mask[i];
  const float3 r = round_trip(masked(vload3(i, y), xi, mi), xi, xo);
  const float e = norm3(r);
  const int last = it + 1 >= max_it;
  if (e < tol) {
    status[i] = POSE_NEWTON_CONVERGED;
    vstore3(xi, i, x_best);
    r_best[i] = e;
    err[i] = e;
    return;
  }
  if (it == 0 || e < r_best[i]) {  // accept this iterate (a NaN residual is accepted only at it 0, then fails)
    vstore3(xi, i, x_best);
    r_best[i] = e;
    err[i] = e;
    const float3 c0 = masked(vload3(i, y + 3 * (size_t)m), (float3)(1.0f, 0.0f, 0.0f), mi),
                 c1 = masked(vload3(i, y + 6 * (size_t)m), (float3)(0.0f, 1.0f, 0.0f), mi),
                 c2 = masked(vload3(i, y + 9 * (size_t)m), (float3)(0.0f, 0.0f, 1.0f), mi);
    const float det = dot(c0, cross(c1, c2));
    if (last || !(fabs(det) > 1e-12f) || !isfinite(det) || !isfinite(e)) {
      status[i] = POSE_FAILED;
      return;
    }
    const float3 step = (float3)(dot(r, cross(c1, c2)), dot(c0, cross(r, c2)), dot(c0, cross(c1, r))) / det;
    vstore3(step, i, d);
    lambda[i] = 1.0f;
    vstore3(xi - step, i, x);
    return;
  }
  // Worse than the best accepted: back along the last step.
  const float l = 0.5f * lambda[i];
  if (last || l < 1.0f / 64.0f) {
    status[i] = POSE_FAILED;
    err[i] = r_best[i];
    return;
  }
  lambda[i] = l;
  vstore3(vload3(i, x_best) - l * vload3(i, d), i, x);
}
