// Marching cubes by a tetrahedral split (marching tetrahedra per cube) over the sign-changing cells
// of an occupancy grid (geometry/mesh/occupancy_grid.hpp, marching_cubes.hpp).
//
// Each cube is split into the six tetrahedra {0, e_a, e_a + e_b, 7} around its main diagonal, one
// per axis order (a, b, c) — the Freudenthal/Kuhn split, the same in every cube, exactly as the
// host isosurface (geometry/mesh/isosurface.cpp) does. Chosen over the 256-case cube tables with an
// ambiguity rule because neighbouring cubes then triangulate their shared face identically by
// construction (the split of a face depends only on the face), so the output is a closed
// 2-manifold wherever the zero set is closed in the box, with no table to get wrong; the price is
// about twice the triangles of table marching cubes.
//
// Corner c of a cube: bit 0 = +x, bit 1 = +y, bit 2 = +z; s_c > 0 inside. In a tetrahedron
// (p0..p3, orientation o = det sign of its edge vectors) with one corner i on its own side the
// triangle is (e_ij, e_ik, e_il) with (i, j, k, l) ordered to positive orientation (swapped once
// more when i is outside), which faces away from the inside; with two and two (i, j inside,
// k, l outside, ordered positively) the quad (e_ik, e_il, e_jl, e_jk) faces outward and is split
// along its shorter diagonal. A vertex is named by its grid edge: key = 8·(lower node) + (offset
// bits from the lower to the upper node, 1..7), lower node = i + N(j + Nk), N = R + 1. Its
// position, computed once per key by mesh_mc_vertices, is lower + t·(upper − lower) with
// t = s_lower / (s_lower − s_upper) ∈ (0, 1).
//
// Order: mesh_mc_count gives every cell its triangle count; the host's exclusive scan gives each
// cell its first triangle; mesh_mc_write writes the cell's triangles there in the fixed tetrahedron
// order. No atomics, so the output is the same bits on every run and thread count.
#include "common.cl"

#ifndef CTRLAVATAR_MUTATE_WINDING
#define CTRLAVATAR_MUTATE_WINDING 0
#endif

__constant int kTet[6][4] = {{0, 1, 3, 7}, {0, 1, 5, 7}, {0, 2, 3, 7}, {0, 2, 6, 7}, {0, 4, 5, 7}, {0, 4, 6, 7}};
__constant int kOrientation[6] = {1, -1, -1, 1, 1, -1};

inline int mc_parity(const int p[4]) {
  int inversions = 0;
  for (int a = 0; a < 4; ++a)
    for (int b = a + 1; b < 4; ++b) inversions += p[a] > p[b];
  return (inversions & 1) ? -1 : 1;
}

inline uint mc_corner_offset(const int c, const uint N) {
  return (uint)(c & 1) + N * ((uint)((c >> 1) & 1) + N * (uint)((c >> 2) & 1));
}

inline uint mc_edge_key(int a, int b, const uint origin, const uint N) {
  if ((a & b) != a) {
    const int t = a;
    a = b;
    b = t;
  }
  return 8u * (origin + mc_corner_offset(a, N)) + (uint)(a ^ b);
}

// The vertex of edge (a, b) in cube-local coordinates (scaled by the spacing h), interpolated from
// the lower corner as mesh_mc_vertices does.
inline float3 mc_local_vertex(int a, int b, const float v[8], const float3 h) {
  if ((a & b) != a) {
    const int t = a;
    a = b;
    b = t;
  }
  const float t = v[a] / (v[a] - v[b]);
  const float3 pa = (float3)((float)(a & 1), (float)((a >> 1) & 1), (float)((a >> 2) & 1));
  const float3 pb = (float3)((float)(b & 1), (float)((b >> 1) & 1), (float)((b >> 2) & 1));
  return (pa + t * (pb - pa)) * h;
}

// Triangulates one cube: returns its triangle count and, when `out` is not null, writes 3 edge keys
// per triangle there.
inline uint mc_polygonize(const float v[8], const uint origin, const uint N, const float3 h, __global uint* out) {
  uint count = 0;
  for (int t = 0; t < 6; ++t) {
    int inside[4], outside[4], n_in = 0, n_out = 0;
    for (int q = 0; q < 4; ++q) {
      if (v[kTet[t][q]] > 0.0f)
        inside[n_in++] = q;
      else
        outside[n_out++] = q;
    }
    if (n_in == 0 || n_out == 0) continue;
    if (n_in == 1 || n_out == 1) {
      if (out) {
        const int lone_inside = n_in == 1;
        int order[4];
        order[0] = lone_inside ? inside[0] : outside[0];
        for (int q = 0, r = 1; q < 4; ++q)
          if (q != order[0]) order[r++] = q;
        int swap = kOrientation[t] * mc_parity(order) < 0;
        if (!lone_inside) swap = !swap;
#if CTRLAVATAR_MUTATE_WINDING
        if (t == 5) swap = !swap;  // tests only: one tetrahedron's lone triangles wound inward
#endif
        if (swap) {
          const int x = order[2];
          order[2] = order[3];
          order[3] = x;
        }
        const int c0 = kTet[t][order[0]];
        out[3 * count + 0] = mc_edge_key(c0, kTet[t][order[1]], origin, N);
        out[3 * count + 1] = mc_edge_key(c0, kTet[t][order[2]], origin, N);
        out[3 * count + 2] = mc_edge_key(c0, kTet[t][order[3]], origin, N);
      }
      count += 1;
    } else {
      if (out) {
        int order[4] = {inside[0], inside[1], outside[0], outside[1]};
        if (kOrientation[t] * mc_parity(order) < 0) {
          const int x = order[2];
          order[2] = order[3];
          order[3] = x;
        }
        const int i = kTet[t][order[0]], j = kTet[t][order[1]], k = kTet[t][order[2]], l = kTet[t][order[3]];
        const uint ik = mc_edge_key(i, k, origin, N), il = mc_edge_key(i, l, origin, N);
        const uint jl = mc_edge_key(j, l, origin, N), jk = mc_edge_key(j, k, origin, N);
        const float3 d1 = mc_local_vertex(i, k, v, h) - mc_local_vertex(j, l, v, h);
        const float3 d2 = mc_local_vertex(i, l, v, h) - mc_local_vertex(j, k, v, h);
        __global uint* o = out + 3 * count;
        if (dot(d1, d1) <= dot(d2, d2)) {
          o[0] = ik; o[1] = il; o[2] = jl;
          o[3] = ik; o[4] = jl; o[5] = jk;
        } else {
          o[0] = il; o[1] = jl; o[2] = jk;
          o[3] = il; o[4] = jk; o[5] = ik;
        }
      }
      count += 2;
    }
  }
  return count;
}

inline void mc_load(__global const float* corners, const uint c, float v[8]) {
  for (int q = 0; q < 8; ++q) v[q] = corners[8 * c + q];
}

// counts[c] = triangles of cell c (corners: 8 values per cell, corner order as above).
__kernel void mesh_mc_count(__global const float* corners, const uint n, __global uint* counts) {
  const uint c = get_global_id(0);
  if (c >= n) return;
  float v[8];
  mc_load(corners, c, v);
  counts[c] = mc_polygonize(v, 0u, 2u, (float3)(1.0f), 0);
}

// The triangles of cell c (grid index cells[c] = i + R(j + Rk)) as edge keys from triangle first[c].
__kernel void mesh_mc_write(__global const float* corners, __global const uint* cells, __global const uint* first,
                            const uint n, const uint R, const float hx, const float hy, const float hz,
                            __global uint* keys) {
  const uint c = get_global_id(0);
  if (c >= n) return;
  float v[8];
  mc_load(corners, c, v);
  const uint cell = cells[c], N = R + 1;
  const uint i = cell % R, j = (cell / R) % R, k = cell / (R * R);
  mc_polygonize(v, i + N * (j + N * k), N, (float3)(hx, hy, hz), keys + 3 * (size_t)first[c]);
}

// Vertex positions of edge keys: ends holds (s_lower, s_upper) per key.
__kernel void mesh_mc_vertices(__global const uint* keys, __global const float* ends, const uint n, const uint N,
                               const float lx, const float ly, const float lz, const float hx, const float hy,
                               const float hz, __global float* positions) {
  const uint e = get_global_id(0);
  if (e >= n) return;
  const uint key = keys[e], node = key >> 3, d = key & 7u;
  const float sa = ends[2 * e], sb = ends[2 * e + 1];
  const float t = sa / (sa - sb);
  const float3 ijk = (float3)((float)(node % N), (float)((node / N) % N), (float)(node / (N * N)));
  const float3 dir = (float3)((float)(d & 1u), (float)((d >> 1) & 1u), (float)((d >> 2) & 1u));
  const float3 p = (float3)(lx, ly, lz) + (ijk + t * dir) * (float3)(hx, hy, hz);
  vstore3(p, e, positions);
}
