// Generalised winding numbers (Jacobson et al. 2013) for inside/outside labels against meshes
// that need not be watertight: w(q) = sum over triangles of solid angle / 4 pi, ~1 inside, ~0
// outside, and smoothly in between across holes. Two kernels: the exact sum over every triangle
// (the reference), and a Barnes-Hut traversal of a bounding-volume tree whose far nodes are
// replaced by a second-order expansion about their area-weighted centre p (Barill et al. 2018).
// With d = p - q, f(x) = (x - q) / (4 pi |x - q|^3), triangle area vectors A_t and centroids c_t:
//   w_node(q) ~ f(p) . N + sum_ij (df_i/dx_j)(p) C_ij,   N = sum_t A_t,  C_ij = sum_t A_t,i (c_t - p)_j,
//   df_i/dx_j = (delta_ij / |d|^3 - 3 d_i d_j / |d|^5) / (4 pi).
#include "common.cl"

#define INV_4PI 0.0795774715459476678f

// Van Oosterom & Strackee: the signed solid angle of triangle (v0, v1, v2) seen from q, over 4 pi.
inline float triangle_winding(const float3 q, const float3 v0, const float3 v1, const float3 v2) {
  const float3 a = v0 - q, b = v1 - q, c = v2 - q;
  const float la = length(a), lb = length(b), lc = length(c);
  const float num = dot(a, cross(b, c));
  const float den = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
  return 2.0f * atan2(num, den) * INV_4PI;
}

__kernel void winding_number_exact(__global const float* queries, __global const float* vertices,
                                   __global const uint* triangles, const uint nq, const uint nt,
                                   __global float* w) {
  const uint i = get_global_id(0);
  if (i >= nq) return;
  const float3 q = vload3(i, queries);
  float s = 0.0f;
  for (uint t = 0; t < nt; ++t) {
    const uint3 f = vload3(t, triangles);
    s += triangle_winding(q, vload3(f.x, vertices), vload3(f.y, vertices), vload3(f.z, vertices));
  }
  w[i] = s;
}

// Tree nodes (16 floats + 4 ints each, see geometry/mesh/winding_number.cpp):
//   node_f[16k..16k+15] = centre (3), radius, area vector N (3), C (9, row-major)
//   node_i[4k..4k+3]  = left child or -1 for a leaf, right child, first triangle, triangle count
// Triangles are stored in tree order. A node is "far" when |q - centre| > beta * radius.
#define WN_STACK 64
__kernel void winding_number_tree(__global const float* queries, __global const float* vertices,
                                  __global const uint* triangles, __global const float* node_f,
                                  __global const int* node_i, const uint nq, const float beta,
                                  __global float* w) {
  const uint i = get_global_id(0);
  if (i >= nq) return;
  const float3 q = vload3(i, queries);
  int stack[WN_STACK];
  int top = 0;
  stack[top++] = 0;
  float s = 0.0f;
  while (top > 0) {
    const int k = stack[--top];
    __global const float* nf = node_f + 16 * k;
    const float3 c = (float3)(nf[0], nf[1], nf[2]);
    const float r = nf[3];
    const float3 d = c - q;
    const float dist = length(d);
    if (dist > beta * r) {
      const float3 N = (float3)(nf[4], nf[5], nf[6]);
      const float inv3 = 1.0f / (dist * dist * dist), inv5 = inv3 / (dist * dist);
      const float3 Cd = (float3)(nf[7] * d.x + nf[8] * d.y + nf[9] * d.z, nf[10] * d.x + nf[11] * d.y + nf[12] * d.z,
                                 nf[13] * d.x + nf[14] * d.y + nf[15] * d.z);
      const float trace = nf[7] + nf[11] + nf[15];
      s += (dot(d, N) * inv3 + trace * inv3 - 3.0f * dot(d, Cd) * inv5) * INV_4PI;
      continue;
    }
    const int left = node_i[4 * k];
    if (left < 0 || top + 2 > WN_STACK) {  // a leaf (or, never in practice, a full stack): exact
      const int first = node_i[4 * k + 2], count = node_i[4 * k + 3];
      for (int t = first; t < first + count; ++t) {
        const uint3 f = vload3((uint)t, triangles);
        s += triangle_winding(q, vload3(f.x, vertices), vload3(f.y, vertices), vload3(f.z, vertices));
      }
      continue;
    }
    stack[top++] = left;
    stack[top++] = node_i[4 * k + 1];
  }
  w[i] = s;
}
