// The avatar's occupancy path and normal loss (geometry/avatar/avatar_loss.cpp; math in
// docs/kernels.md "## geometry/avatar"). Rows are sampled deformed points x_d, each with the root
// x_c the deformer chose (chosen < 0: no valid root).
//   occupancy of a point without a root: the constant logit −100 (no gradient), as the reference;
//   normal at x_d: n = −normalize(J⁻ᵀ ∇_c occ), J = ∂LBS/∂x_c at the root (the chain rule
//   ∂occ/∂x_d = ∂occ/∂x_c · J⁻¹), ∇_c occ the total gradient through the IDN (slabs 1..3 of the
//   model's output); J⁻¹ is a constant of the loss, as the reference's detached Broyden inverse.
#include "common.cl"
#include "deform_mlp.cl"

#define AVATAR_NO_ROOT_LOGIT (-100.0f)

// Roots without a valid choice hold NaN (roots_choose): evaluate the networks at 0 there.
__kernel void avatar_clean_roots(__global float* x, __global const int* chosen, const uint count) {
  const uint i = get_global_id(0);
  if (i >= count) return;
  if (chosen[i] < 0) vstore3((float3)(0.0f), i, x);
}

// score[valid[k]] = packed[k]: the logits of the m valid roots (gathered by broyden_mlp_gather),
// back to their (point, initial bone) rows; other rows are never read (roots_choose skips them).
__kernel void avatar_scatter_scores(__global const uint* valid, __global const float* packed, const uint m,
                                    __global float* score) {
  const uint k = get_global_id(0);
  if (k >= m) return;
  score[valid[k]] = packed[k];
}

// out (count x 1) = the logit at the root, or −100 without one.
__kernel void avatar_root_logit(__global const float* occ, __global const int* chosen, const uint count,
                                __global float* out) {
  const uint i = get_global_id(0);
  if (i >= count) return;
  out[i] = chosen[i] >= 0 ? occ[i] : AVATAR_NO_ROOT_LOGIT;
}

// d_occ (slabs x count) := 0 on rows without a root: their logit is a constant.
__kernel void avatar_mask_rows(__global float* d, __global const int* chosen, const uint count, const uint slabs) {
  const uint i = get_global_id(0);
  if (i >= count) return;
  if (chosen[i] >= 0) return;
  for (uint s = 0; s < slabs; ++s) d[(size_t)s * count + i] = 0.0f;
}

// J⁻¹ (count x 9, row-major) of ∂LBS/∂x_c at each root from the field with tangents (w, ∂w/∂x);
// the identity where there is no root or J is singular (those rows carry no normal gradient).
__kernel void avatar_lbs_jacobian_inverse(__global const float* x, __global const int* chosen,
                                          __global const float* field, __global const float* T, const uint count,
                                          const uint J, __global float* jinv) {
  const uint i = get_global_id(0);
  if (i >= count) return;
  float a[12], Jm[9], Ji[9];
  int ok = chosen[i] >= 0;
  if (ok) {
    blend_rows(field + (size_t)i * J, T, J, a);
    lbs_jacobian(field, count, i, T, J, a, vload3(i, x), Jm);
    ok = invert3(Jm, Ji);
  }
  for (int e = 0; e < 9; ++e) jinv[(size_t)i * 9 + e] = ok ? Ji[e] : (e % 4 == 0 ? 1.0f : 0.0f);
}

inline float3 avatar_grad_c(__global const float* occ4, const uint count, const uint i) {
  return (float3)(occ4[count + i], occ4[2 * count + i], occ4[3 * count + i]);
}

// n = −u/max(‖u‖, eps), u = J⁻ᵀ g_c (count x 3).
__kernel void avatar_normal_forward(__global const float* occ4, __global const float* jinv, const uint count,
                                    const float eps, __global float* n) {
  const uint i = get_global_id(0);
  if (i >= count) return;
  float m[9];
  for (int e = 0; e < 9; ++e) m[e] = jinv[(size_t)i * 9 + e];
  const float3 u = mat3t_vec(m, avatar_grad_c(occ4, count, i));
  vstore3(-u / fmax(length(u), eps), i, n);
}

// d_occ4: slab 0 = 0, slabs 1..3 = dL/dg_c = J⁻¹ dL/du, dL/du = −(dn − û(û·dn))/‖u‖ (for ‖u‖ > eps;
// below it n = −u/eps and dL/du = −dn/eps).
__kernel void avatar_normal_backward(__global const float* occ4, __global const float* jinv,
                                     __global const float* dn, const uint count, const float eps,
                                     __global float* d_occ4) {
  const uint i = get_global_id(0);
  if (i >= count) return;
  float m[9];
  for (int e = 0; e < 9; ++e) m[e] = jinv[(size_t)i * 9 + e];
  const float3 u = mat3t_vec(m, avatar_grad_c(occ4, count, i));
  const float len = length(u);
  const float3 g = vload3(i, dn);
  float3 du;
  if (len > eps) {
    const float3 h = u / len;
    du = -(g - h * dot(h, g)) / len;
  } else {
    du = -g / eps;
  }
#ifdef CTRLAVATAR_MUTATE_BACKWARD
  const float3 dg = mat3t_vec(m, du);  // the transpose where J⁻¹ belongs
#else
  const float3 dg = mat3_vec(m, du);
#endif
  d_occ4[i] = 0.0f;
  d_occ4[count + i] = dg.x;
  d_occ4[2 * count + i] = dg.y;
  d_occ4[3 * count + i] = dg.z;
}
