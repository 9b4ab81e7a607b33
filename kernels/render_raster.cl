// A deterministic rasterizer of triangles with per-vertex attributes and a bilinear texture,
// forward and backward side by side (host side: render/rasterizer.hpp; math: docs/kernels.md).
//
// Forward, per view:
//   raster_project   x_c = R X + t per vertex.
//   raster_setup     per triangle: homogeneous screen vertices h_i = (fx x, fy y, w) with w = z
//                    (perspective) or 1 (orthographic), relative to the principal point; edge
//                    coefficients c_i = h_j x h_k ((i,j,k) cyclic); the box of pixel centres of the
//                    triangle clipped to z >= near (empty: culled).
//   For a pixel p = (u - cx, v - cy, 1): e_i = det(h_j, h_k, p) = c_i . p (linear in u, v; evaluated
//   as a 2-D cross product relative to p, see raster_cover) and the perspective-correct
//   barycentrics are b_i = e_i / (e_0 + e_1 + e_2) (the ray meets the triangle's plane at
//   sum b_i x_c,i). The pixel is covered when every e_i has the sign of the sum, or is 0 on a
//   "top-left" edge (c_i.x > 0, or c_i.x == 0 and c_i.y > 0 after the sign): the tie rule is the
//   sample point pushed by (eps, eps^2), so a pixel on an edge two triangles share is covered by
//   exactly one. It is exact because the neighbour's coefficients are -c_i bit for bit (no fp
//   contraction in this file) and e_i is evaluated by the same expression. Depth z = sum b_i z_i
//   must be >= near: this clips triangles that cross the camera plane without splitting them.
//   raster_bin_count / (host scan) / raster_bin_fill / raster_bin_sort: each 8x8 tile gets the
//                    list of triangles whose boxes meet it, sized by a count pass first (no fixed
//                    capacity, nothing dropped), filled through integer atomic slots and then sorted
//                    into triangle order (unique, so deterministic whatever the atomics' order).
//   raster_tiles (CPUs: a work-item per tile) / raster_pixels (GPUs: a work-item per pixel), the
//                    same bits: over the tile's list, nearest z wins, ties keep the lower triangle
//                    id (strict < over an ascending list). Outputs: triangle id (-1 = background),
//                    (b1, b2), depth (+inf = background).
//   raster_shade     a_c = b0 A_0c + b1 A_1c + b2 A_2c with b0 = 1 - b1 - b2, then the texture at
//                    uv = sum b_i uv_i, bilinear, clamp to edge; the background colour elsewhere.
// Backward (to attributes and texels; not to positions, the b_i are constants here):
//   raster_grad_corners   dL/dA_(t,i,c) = sum over pixels of t (its box, row-major) b_i g_c
//   raster_grad_vertices  dL/dA_(v,c) = sum over views, then over v's (triangle, corner) pairs in
//                         triangle order: fixed order, no atomics.
//   raster_grad_texture_partial / _reduce: pixels split in P fixed ranges, each accumulates its
//                         bilinear taps into its own copy; copies summed in order 0..P-1.
#pragma OPENCL FP_CONTRACT OFF
#include "common.cl"

// Test-only: -DCTRLAVATAR_MUTATE_BACKWARD=1 breaks corner 0's attribute gradient and the texel
// weights, so the finite-difference checks can be shown to fail (tests/render/raster_test.cpp).
#ifndef CTRLAVATAR_MUTATE_BACKWARD
#define CTRLAVATAR_MUTATE_BACKWARD 0
#endif

#define RASTER_CAMERA_FLOATS 20  // R (9, row-major), t (3), fx, fy, cx, cy, near, orthographic, 2 unused
#define RASTER_TILE 8
#define RASTER_CHANNEL_BLOCK 16
#define RASTER_BOX_SLACK 0.015625f  // 1/64 px
#define RASTER_SETUP_FLOATS 18  // h0, h1, h2, z0, z1, z2, (d e_i/du, d e_i/dv) for i = 0..2

__kernel void raster_project(__global const float* positions, const uint n_vertices, const uint n_views,
                             __global const float* cameras, __global float4* camera_points) {
  const uint i = get_global_id(0), view = get_global_id(1);
  if (i >= n_vertices || view >= n_views) return;
  __global const float* c = cameras + view * RASTER_CAMERA_FLOATS;
  const float x = positions[3 * i], y = positions[3 * i + 1], z = positions[3 * i + 2];
  float4 p;
  p.x = c[0] * x + c[1] * y + c[2] * z + c[9];
  p.y = c[3] * x + c[4] * y + c[5] * z + c[10];
  p.z = c[6] * x + c[7] * y + c[8] * z + c[11];
  p.w = 0.0f;
  camera_points[(size_t)view * n_vertices + i] = p;
}

inline float3 raster_homogeneous(const float4 p, __global const float* c) {
  return (float3)(c[12] * p.x, c[13] * p.y, c[17] != 0.0f ? 1.0f : p.z);
}

inline float3 raster_cross(const float3 a, const float3 b) {
  return (float3)(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}

// Per (triangle, view): setup = h0, h1, h2, z0, z1, z2, then the (x, y) parts of c0, c1, c2; box = x0, y0, x1, y1
// (inclusive pixels; x0 > x1 when the triangle is culled: degenerate, behind near, off-screen).
// Widens the bounds by the projection of camera-space point q (w = z clamped to near, or 1).
inline void raster_extend(const float4 q, __global const float* c, const int ortho, const float near, float4* bounds) {
  const float w = ortho ? 1.0f : fmax(q.z, near);
  const float u = c[12] * q.x / w + c[14], v = c[13] * q.y / w + c[15];
  *bounds = (float4)(fmin(bounds->x, u), fmin(bounds->y, v), fmax(bounds->z, u), fmax(bounds->w, v));
}

// One edge a -> b of Sutherland-Hodgman against z >= near: a if it is kept, and the crossing.
inline int raster_clip_edge(const float4 a, const float4 b, __global const float* c, const int ortho, const float near,
                            float4* bounds) {
  const float da = a.z - near, db = b.z - near;
  int n = 0;
  if (da >= 0.0f) raster_extend(a, c, ortho, near, bounds), ++n;
  if ((da >= 0.0f) != (db >= 0.0f)) raster_extend(a + (da / (da - db)) * (b - a), c, ortho, near, bounds), ++n;
  return n;
}

__kernel void raster_setup(__global const float4* camera_points, __global const uint* triangles,
                           const uint n_vertices, const uint n_triangles, const uint n_views,
                           __global const float* cameras, const int width, const int height,
                           __global float* setup, __global int4* boxes) {
  const uint t = get_global_id(0), view = get_global_id(1);
  if (t >= n_triangles || view >= n_views) return;
  __global const float* c = cameras + view * RASTER_CAMERA_FLOATS;
  const size_t o = (size_t)view * n_triangles + t;
  __global const float4* P = camera_points + (size_t)view * n_vertices;
  const float4 p0 = P[triangles[3 * t]], p1 = P[triangles[3 * t + 1]], p2 = P[triangles[3 * t + 2]];
  const float3 h0 = raster_homogeneous(p0, c), h1 = raster_homogeneous(p1, c), h2 = raster_homogeneous(p2, c);
  const float3 c0 = raster_cross(h1, h2), c1 = raster_cross(h2, h0), c2 = raster_cross(h0, h1);
  __global float* s = setup + o * RASTER_SETUP_FLOATS;
  s[0] = h0.x, s[1] = h0.y, s[2] = h0.z, s[3] = h1.x, s[4] = h1.y, s[5] = h1.z;
  s[6] = h2.x, s[7] = h2.y, s[8] = h2.z, s[9] = p0.z, s[10] = p1.z, s[11] = p2.z;
  s[12] = c0.x, s[13] = c0.y, s[14] = c1.x, s[15] = c1.y, s[16] = c2.x, s[17] = c2.y;
  const float near = c[16];
  const int ortho = c[17] != 0.0f;
  const float det = h0.x * c0.x + h0.y * c0.y + h0.z * c0.z;
  int4 box = (int4)(1, 1, 0, 0);
  if (det != 0.0f && isfinite(det)) {
    // Clip to z >= near (Sutherland-Hodgman, up to 4 vertices), project, take the bounds
    // (umin, vmin, umax, vmax).
    float4 bounds = (float4)(INFINITY, INFINITY, -INFINITY, -INFINITY);
    const int n = raster_clip_edge(p0, p1, c, ortho, near, &bounds) + raster_clip_edge(p1, p2, c, ortho, near, &bounds) +
                  raster_clip_edge(p2, p0, c, ortho, near, &bounds);
    if (n > 0) {
      // The pixel centres (integers) within 1/64 px of the bounds: the edge test decides, the box
      // only has to contain what it can accept (its rounding is far below 1/64 px). A triangle
      // between pixel centres gets an empty box and is culled here.
      const float umin = clamp(ceil(bounds.x - RASTER_BOX_SLACK), -1.0f, (float)width);
      const float umax = clamp(floor(bounds.z + RASTER_BOX_SLACK), -1.0f, (float)width);
      const float vmin = clamp(ceil(bounds.y - RASTER_BOX_SLACK), -1.0f, (float)height);
      const float vmax = clamp(floor(bounds.w + RASTER_BOX_SLACK), -1.0f, (float)height);
      box = (int4)(max((int)umin, 0), max((int)vmin, 0), min((int)umax, width - 1), min((int)vmax, height - 1));
      if (box.x > box.z || box.y > box.w) box = (int4)(1, 1, 0, 0);
    }
  }
  boxes[o] = box;
}

// Per (triangle, view): +1 for each tile its box meets (integer atomics: the counts are exact in
// any order). `counts` is zeroed by the host first.
__kernel void raster_bin_count(__global const int4* boxes, const uint n_triangles, const uint n_views,
                               const int tiles_x, const int tiles_y, __global volatile uint* counts) {
  const uint t = get_global_id(0), view = get_global_id(1);
  if (t >= n_triangles || view >= n_views) return;
  const int4 b = boxes[(size_t)view * n_triangles + t];
  if (b.x > b.z) return;
  __global volatile uint* c = counts + (size_t)view * tiles_x * tiles_y;
  for (int ty = b.y / RASTER_TILE; ty <= b.w / RASTER_TILE; ++ty)
    for (int tx = b.x / RASTER_TILE; tx <= b.z / RASTER_TILE; ++tx) atomic_inc(c + ty * tiles_x + tx);
}

// Per (triangle, view): its id into each of its tiles' lists at a slot taken from the tile's
// cursor (set to the tile's offset by the host). The order within a list is arbitrary here;
// raster_bin_sort makes it triangle order, so the lists are the same bits on every run.
__kernel void raster_bin_fill(__global const int4* boxes, const uint n_triangles, const uint n_views,
                              const int tiles_x, const int tiles_y, __global volatile uint* cursors,
                              __global uint* lists) {
  const uint t = get_global_id(0), view = get_global_id(1);
  if (t >= n_triangles || view >= n_views) return;
  const int4 b = boxes[(size_t)view * n_triangles + t];
  if (b.x > b.z) return;
  __global volatile uint* c = cursors + (size_t)view * tiles_x * tiles_y;
  for (int ty = b.y / RASTER_TILE; ty <= b.w / RASTER_TILE; ++ty)
    for (int tx = b.x / RASTER_TILE; tx <= b.z / RASTER_TILE; ++tx) lists[atomic_inc(c + ty * tiles_x + tx)] = t;
}

inline void raster_sift(__global uint* a, uint root, const uint end) {
  while (2 * root + 1 < end) {
    uint child = 2 * root + 1;
    if (child + 1 < end && a[child] < a[child + 1]) ++child;
    if (!(a[root] < a[child])) return;
    const uint s = a[root];
    a[root] = a[child], a[child] = s;
    root = child;
  }
}

// Sorts each tile's list ascending (ids are unique in a list, so the result is unique):
// insertion sort for short lists, heapsort (in place, O(n log n)) for long ones.
__kernel void raster_bin_sort(__global const ulong* offsets, __global const uint* counts, const uint n_tiles,
                              __global uint* lists) {
  const uint tile = get_global_id(0);
  if (tile >= n_tiles) return;
  __global uint* a = lists + offsets[tile];
  const uint n = counts[tile];
  if (n <= 32) {
    for (uint i = 1; i < n; ++i) {
      const uint v = a[i];
      uint j = i;
      for (; j > 0 && a[j - 1] > v; --j) a[j] = a[j - 1];
      a[j] = v;
    }
    return;
  }
  for (uint start = n / 2; start-- > 0;) raster_sift(a, start, n);
  for (uint end = n - 1; end > 0; --end) {
    const uint s = a[0];
    a[0] = a[end], a[end] = s;
    raster_sift(a, 0, end);
  }
}

// The coverage test (see the file top). Returns 1 and the barycentrics and depth when covered.
inline int raster_cover(const float* s, const float px, const float py, const float near, float* b1,
                        float* b2, float* z) {
  // e_i = det(h_j, h_k, p) as the 2-D cross product of a_j = h_j - w_j p and a_k: exactly 0 at
  // an orthographic vertex on a pixel centre, exactly negated for the neighbour across an edge.
  const float ax0 = s[0] - s[2] * px, ay0 = s[1] - s[2] * py;
  const float ax1 = s[3] - s[5] * px, ay1 = s[4] - s[5] * py;
  const float ax2 = s[6] - s[8] * px, ay2 = s[7] - s[8] * py;
  const float e0 = ax1 * ay2 - ay1 * ax2;
  const float e1 = ax2 * ay0 - ay2 * ax0;
  const float e2 = ax0 * ay1 - ay0 * ax1;
  const float sum = e0 + e1 + e2;
  if (!(sum != 0.0f) || !isfinite(sum)) return 0;
  const float g = sum > 0.0f ? 1.0f : -1.0f;
  const float f0 = g * e0, f1 = g * e1, f2 = g * e2;
  if (f0 < 0.0f || f1 < 0.0f || f2 < 0.0f) return 0;
  if (f0 == 0.0f && !(g * s[12] > 0.0f || (g * s[12] == 0.0f && g * s[13] > 0.0f))) return 0;
  if (f1 == 0.0f && !(g * s[14] > 0.0f || (g * s[14] == 0.0f && g * s[15] > 0.0f))) return 0;
  if (f2 == 0.0f && !(g * s[16] > 0.0f || (g * s[16] == 0.0f && g * s[17] > 0.0f))) return 0;
  const float inv = 1.0f / sum;
  const float c1 = e1 * inv, c2 = e2 * inv, c0 = 1.0f - c1 - c2;
  const float depth = c0 * s[9] + c1 * s[10] + c2 * s[11];
  if (!(depth >= near)) return 0;
  *b1 = c1, *b2 = c2, *z = depth;
  return 1;
}

// One work-item per pixel, one 8x8 work-group per tile; global (tiles_x*8, tiles_y*8, views).
// (The GPU path: wide and uniform within a group.)
__kernel void raster_pixels(__global const float* setup, __global const int4* boxes, __global const ulong* offsets,
                            __global const uint* counts, __global const uint* lists, __global const float* cameras,
                            const uint n_triangles, const int width, const int height, const int tiles_x,
                            const int tiles_y, __global int* ids, __global float2* barys, __global float* depths) {
  const int x = get_global_id(0), y = get_global_id(1);
  const uint view = get_global_id(2);
  if (x >= width || y >= height) return;
  __global const float* c = cameras + view * RASTER_CAMERA_FLOATS;
  const float px = (float)x - c[14], py = (float)y - c[15], near = c[16];
  const size_t tile = (size_t)view * tiles_x * tiles_y + (size_t)(y / RASTER_TILE) * tiles_x + x / RASTER_TILE;
  __global const uint* list = lists + offsets[tile];
  const uint n = counts[tile];
  float best = INFINITY, bb1 = 0.0f, bb2 = 0.0f;
  int id = -1;
  for (uint k = 0; k < n; ++k) {
    const uint t = list[k];
    const size_t o = (size_t)view * n_triangles + t;
    const int4 b = boxes[o];
    if (x < b.x || x > b.z || y < b.y || y > b.w) continue;
    float s[RASTER_SETUP_FLOATS];
    for (int j = 0; j < RASTER_SETUP_FLOATS; ++j) s[j] = setup[o * RASTER_SETUP_FLOATS + j];
    float b1, b2, z;
    if (raster_cover(s, px, py, near, &b1, &b2, &z) && z < best) best = z, bb1 = b1, bb2 = b2, id = (int)t;
  }
  const size_t p = ((size_t)view * height + y) * width + x;
  ids[p] = id;
  barys[p] = (float2)(bb1, bb2);
  depths[p] = best;
}

// The same result with one work-item per tile: each triangle of the list over the pixels of its
// box within the tile (the CPU path: short inner loops over contiguous pixels, no divergence).
// Each pixel sees the same triangles in the same order with the same test, so the bits are equal.
__kernel void raster_tiles(__global const float* setup, __global const int4* boxes, __global const ulong* offsets,
                           __global const uint* counts, __global const uint* lists, __global const float* cameras,
                           const uint n_triangles, const int width, const int height, const int tiles_x,
                           const int tiles_y, const uint n_views, __global int* ids, __global float2* barys,
                           __global float* depths) {
  const uint tile_i = get_global_id(0), view = get_global_id(1);
  if (tile_i >= (uint)(tiles_x * tiles_y) || view >= n_views) return;
  __global const float* c = cameras + view * RASTER_CAMERA_FLOATS;
  const float cx = c[14], cy = c[15], near = c[16];
  const int x0 = (tile_i % tiles_x) * RASTER_TILE, y0 = (tile_i / tiles_x) * RASTER_TILE;
  float best[RASTER_TILE * RASTER_TILE], bb1[RASTER_TILE * RASTER_TILE], bb2[RASTER_TILE * RASTER_TILE];
  int id[RASTER_TILE * RASTER_TILE];
  for (int i = 0; i < RASTER_TILE * RASTER_TILE; ++i) best[i] = INFINITY, bb1[i] = 0.0f, bb2[i] = 0.0f, id[i] = -1;
  const size_t tile = (size_t)view * tiles_x * tiles_y + tile_i;
  __global const uint* list = lists + offsets[tile];
  const uint n = counts[tile];
  for (uint k = 0; k < n; ++k) {
    const uint t = list[k];
    const size_t o = (size_t)view * n_triangles + t;
    const int4 b = boxes[o];
    const int xa = max(b.x, x0), xb = min(b.z, x0 + RASTER_TILE - 1);
    const int ya = max(b.y, y0), yb = min(b.w, y0 + RASTER_TILE - 1);
    float s[RASTER_SETUP_FLOATS];
    for (int j = 0; j < RASTER_SETUP_FLOATS; ++j) s[j] = setup[o * RASTER_SETUP_FLOATS + j];
    for (int y = ya; y <= yb; ++y)
      for (int x = xa; x <= xb; ++x) {
        float b1, b2, z;
        const int i = (y - y0) * RASTER_TILE + (x - x0);
        if (raster_cover(s, (float)x - cx, (float)y - cy, near, &b1, &b2, &z) && z < best[i])
          best[i] = z, bb1[i] = b1, bb2[i] = b2, id[i] = (int)t;
      }
  }
  for (int ty = 0; ty < RASTER_TILE && y0 + ty < height; ++ty)
    for (int tx = 0; tx < RASTER_TILE && x0 + tx < width; ++tx) {
      const int i = ty * RASTER_TILE + tx;
      const size_t p = ((size_t)view * height + y0 + ty) * width + x0 + tx;
      ids[p] = id[i];
      barys[p] = (float2)(bb1[i], bb2[i]);
      depths[p] = best[i];
    }
}

// Bilinear texture taps at uv (v up: v = 0 is the image's last row), clamp to edge.
inline void raster_taps(const float2 uv, const int tw, const int th, int idx[4], float w[4]) {
  const float s = uv.x * (float)tw - 0.5f, t = (1.0f - uv.y) * (float)th - 0.5f;
  const float fs = floor(s), ft = floor(t);
  const float as = s - fs, at = t - ft;
  const int x0 = clamp((int)fs, 0, tw - 1), x1 = clamp((int)fs + 1, 0, tw - 1);
  const int y0 = clamp((int)ft, 0, th - 1), y1 = clamp((int)ft + 1, 0, th - 1);
  idx[0] = y0 * tw + x0, idx[1] = y0 * tw + x1, idx[2] = y1 * tw + x0, idx[3] = y1 * tw + x1;
  w[0] = (1.0f - as) * (1.0f - at), w[1] = as * (1.0f - at), w[2] = (1.0f - as) * at, w[3] = as * at;
}

inline float2 raster_uv(__global const float* uvs, __global const uint* triangles, const int t, const float b1,
                        const float b2) {
  const float b0 = 1.0f - b1 - b2;
  const uint i0 = triangles[3 * t], i1 = triangles[3 * t + 1], i2 = triangles[3 * t + 2];
  return (float2)(b0 * uvs[2 * i0] + b1 * uvs[2 * i1] + b2 * uvs[2 * i2],
                  b0 * uvs[2 * i0 + 1] + b1 * uvs[2 * i1 + 1] + b2 * uvs[2 * i2 + 1]);
}

// image[p][0..C) = interpolated attributes, [C..C+CT) = texture; background where uncovered.
// (uvs and texture are unused, but must be valid buffers, when CT == 0.)
__kernel void raster_shade(__global const int* ids, __global const float2* barys, __global const uint* triangles,
                           __global const float* attributes, const int C, __global const float* uvs,
                           __global const float* texture, const int tw, const int th, const int CT,
                           __global const float* background, const uint n_pixels, __global float* image) {
  const uint p = get_global_id(0);
  if (p >= n_pixels) return;
  const int CO = C + CT;
  __global float* out = image + (size_t)p * CO;
  const int t = ids[p];
  if (t < 0) {
    for (int k = 0; k < CO; ++k) out[k] = background[k];
    return;
  }
  const float b1 = barys[p].x, b2 = barys[p].y, b0 = 1.0f - b1 - b2;
  const uint i0 = triangles[3 * t], i1 = triangles[3 * t + 1], i2 = triangles[3 * t + 2];
  for (int k = 0; k < C; ++k)
    out[k] = b0 * attributes[(size_t)i0 * C + k] + b1 * attributes[(size_t)i1 * C + k] +
             b2 * attributes[(size_t)i2 * C + k];
  if (CT == 0) return;
  int idx[4];
  float w[4];
  raster_taps(raster_uv(uvs, triangles, t, b1, b2), tw, th, idx, w);
  for (int k = 0; k < CT; ++k)
    out[C + k] = w[0] * texture[(size_t)idx[0] * CT + k] + w[1] * texture[(size_t)idx[1] * CT + k] +
                 w[2] * texture[(size_t)idx[2] * CT + k] + w[3] * texture[(size_t)idx[3] * CT + k];
}

// dL/d(corner attribute) per (triangle, view): grad_corners[((view*T + t)*3 + i)*C + k].
__kernel void raster_grad_corners(__global const int* ids, __global const float2* barys, __global const int4* boxes,
                                  __global const float* grad_image, const int C, const int CO,
                                  const uint n_triangles, const uint n_views, const int width, const int height,
                                  __global float* grad_corners) {
  const uint t = get_global_id(0), view = get_global_id(1);
  if (t >= n_triangles || view >= n_views) return;
  const size_t o = (size_t)view * n_triangles + t;
  const int4 b = boxes[o];
  __global float* out = grad_corners + o * 3 * C;
  for (int k0 = 0; k0 < C; k0 += RASTER_CHANNEL_BLOCK) {
    const int kn = min(RASTER_CHANNEL_BLOCK, C - k0);
    float acc[3][RASTER_CHANNEL_BLOCK];
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < RASTER_CHANNEL_BLOCK; ++k) acc[i][k] = 0.0f;
    for (int y = b.y; y <= b.w; ++y)
      for (int x = b.x; x <= b.z; ++x) {
        const size_t p = ((size_t)view * height + y) * width + x;
        if (ids[p] != (int)t) continue;
        const float b1 = barys[p].x, b2 = barys[p].y;
        float w0 = 1.0f - b1 - b2;
#if CTRLAVATAR_MUTATE_BACKWARD
        w0 *= 1.01f;
#endif
        __global const float* g = grad_image + p * CO + k0;
        for (int k = 0; k < kn; ++k) {
          acc[0][k] += w0 * g[k];
          acc[1][k] += b1 * g[k];
          acc[2][k] += b2 * g[k];
        }
      }
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < kn; ++k) out[i * C + k0 + k] = acc[i][k];
  }
}

// dL/dA[v][k] = sum over views, then over v's corners (CSR, in triangle order).
__kernel void raster_grad_vertices(__global const float* grad_corners, __global const uint* corner_start,
                                   __global const uint* corners, const int C, const uint n_vertices,
                                   const uint n_triangles, const uint n_views, __global float* grad_attributes) {
  const uint v = get_global_id(0);
  if (v >= n_vertices) return;
  const uint a = corner_start[v], e = corner_start[v + 1];
  for (int k = 0; k < C; ++k) {
    float acc = 0.0f;
    for (uint view = 0; view < n_views; ++view)
      for (uint j = a; j < e; ++j)  // corners[j] = 3 * triangle + corner
        acc += grad_corners[((size_t)view * n_triangles * 3 + corners[j]) * C + k];
    grad_attributes[(size_t)v * C + k] = acc;
  }
}

// Part `part` of P: pixels [part*chunk, (part+1)*chunk) into partial[part][texel][k], zeroed here first.
__kernel void raster_grad_texture_partial(__global const int* ids, __global const float2* barys,
                                          __global const uint* triangles, __global const float* uvs,
                                          __global const float* grad_image, const int C, const int CT,
                                          const int tw, const int th, const uint n_pixels, const uint chunk,
                                          const uint parts, __global float* partial) {
  const uint part = get_global_id(0);
  if (part >= parts) return;
  const size_t n_tex = (size_t)tw * th * CT;
  __global float* acc = partial + part * n_tex;
  for (size_t i = 0; i < n_tex; ++i) acc[i] = 0.0f;
  const uint end = min(n_pixels, (part + 1) * chunk);
  const int CO = C + CT;
  for (uint p = part * chunk; p < end; ++p) {
    const int t = ids[p];
    if (t < 0) continue;
    int idx[4];
    float w[4];
    raster_taps(raster_uv(uvs, triangles, t, barys[p].x, barys[p].y), tw, th, idx, w);
#if CTRLAVATAR_MUTATE_BACKWARD
    const float sw = w[1];
    w[1] = w[2], w[2] = sw;
#endif
    __global const float* g = grad_image + (size_t)p * CO + C;
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < CT; ++k) acc[(size_t)idx[j] * CT + k] += w[j] * g[k];
  }
}

__kernel void raster_grad_texture_reduce(__global const float* partial, const uint n, const uint parts,
                                         __global float* grad_texture) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  float s = 0.0f;
  for (uint part = 0; part < parts; ++part) s += partial[(size_t)part * n + i];
  grad_texture[i] = s;
}
