// Exact point-to-mesh distance in float32: per query, a traversal of the bounding-volume tree of
// geometry/mesh/mesh_distance.cpp (nearest child first; a node is skipped when its box is no nearer
// than the best triangle so far) and Ericson's closest point of each leaf triangle:
//   d1 = ab·ap, d2 = ac·ap, d3 = ab·bp, d4 = ac·bp, d5 = ab·cp, d6 = ac·cp,
//   va = d3 d6 − d5 d4, vb = d5 d2 − d1 d6, vc = d1 d4 − d3 d2
// pick the Voronoi region (vertex a/b/c, edge ab/ac/bc, or the face with barycentrics vb, vc over
// va + vb + vc). One work-item per query, no shared state: results do not depend on scheduling.
// Forward only (a metric, not a loss).
//
// Tree layout (see DeviceTriangleTree):
//   node_f[8k..8k+7] = box lo (3), pad, box hi (3), pad — boxes of the float positions
//   node_i[4k..4k+3] = left child or -1 for a leaf, right child, first triangle, triangle count
//   triangles in tree order; order[k] = the original index of tree triangle k.
#include "common.cl"

#define MD_STACK 64

inline float3 closest_on_triangle(const float3 p, const float3 a, const float3 b, const float3 c) {
  const float3 ab = b - a, ac = c - a, ap = p - a;
  const float d1 = dot(ab, ap), d2 = dot(ac, ap);
  if (d1 <= 0.0f && d2 <= 0.0f) return a;
  const float3 bp = p - b;
  const float d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0.0f && d4 <= d3) return b;
  const float vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0f && d1 >= 0.0f && d3 <= 0.0f) return a + (d1 / (d1 - d3)) * ab;
  const float3 cp = p - c;
  const float d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0.0f && d5 <= d6) return c;
  const float vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0f && d2 >= 0.0f && d6 <= 0.0f) return a + (d2 / (d2 - d6)) * ac;
  const float va = d3 * d6 - d5 * d4;
  if (va <= 0.0f && (d4 - d3) >= 0.0f && (d5 - d6) >= 0.0f) return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  const float denom = 1.0f / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

inline float box_distance2(const float3 p, __global const float* node_f, const int k) {
  const float3 lo = vload3(0, node_f + 8 * k), hi = vload3(0, node_f + 8 * k + 4);
  const float3 d = fmax(fmax(lo - p, p - hi), (float3)(0.0f));
  return dot(d, d);
}

__kernel void mesh_closest_point(__global const float* queries, __global const float* vertices,
                                 __global const uint* triangles, __global const float* node_f,
                                 __global const int* node_i, __global const int* order, const uint nq,
                                 __global float* distance, __global int* triangle, __global float* closest) {
  const uint i = get_global_id(0);
  if (i >= nq) return;
  const float3 p = vload3(i, queries);
  float best = INFINITY;  // squared
  int best_t = -1;
  float3 best_c = (float3)(NAN);
  int stack[MD_STACK];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const int k = stack[--top];
    if (box_distance2(p, node_f, k) >= best) continue;
    const int left = node_i[4 * k];
    if (left < 0) {
      const int first = node_i[4 * k + 2], count = node_i[4 * k + 3];
      for (int t = first; t < first + count; ++t) {
        const uint3 f = vload3(t, triangles);
        const float3 c = closest_on_triangle(p, vload3(f.x, vertices), vload3(f.y, vertices), vload3(f.z, vertices));
        const float3 e = p - c;
        const float d2 = dot(e, e);
        if (d2 < best) {
          best = d2;
          best_t = order[t];
          best_c = c;
        }
      }
      continue;
    }
    const int right = node_i[4 * k + 1];
    // The nearer child last, so it is searched first. The host checks the depth fits the stack.
    if (box_distance2(p, node_f, left) <= box_distance2(p, node_f, right)) {
      stack[top++] = right;
      stack[top++] = left;
    } else {
      stack[top++] = left;
      stack[top++] = right;
    }
  }
  distance[i] = sqrt(best);
  triangle[i] = best_t;
  vstore3(best_c, i, closest);
}
