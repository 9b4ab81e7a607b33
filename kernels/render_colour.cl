// The colour field's own element-wise steps (render/color_field.cpp); the network itself is nn/'s
// MLP (frequency encoding, Linear, Softplus, Sigmoid: their kernels and math are nn/'s).
// The field evaluates a list of rows (vertex indices: every vertex, or those a texture step's views
// can see); i indexes a chunk of that list, v = rows[start + i] is the vertex.
//   colour_pack:    in[i] = [x_c(v), n_c(v)]  (6 floats: the MLP's raw input, which it encodes as
//                   PE₁₀ of all six: 6·21 = 126 features)
//   colour_scatter: colour(v) = out[i]  (3 floats; the other vertices' colours are left as they are)
//   colour_slice:   d[i] = dL/dcolour(v)  (3 floats: a chunk of the rasterizer's vertex gradient as
//                   the MLP's output gradient; the backward's entry point)
// Neither is differentiated through: the canonical positions and normals are data.
#include "common.cl"

// Test-only: -DCTRLAVATAR_MUTATE_BACKWARD=1 drops the blue channel's gradient, so the field's
// finite-difference check must fail (tests/render/color_field_test.cpp).
#ifndef CTRLAVATAR_MUTATE_BACKWARD
#define CTRLAVATAR_MUTATE_BACKWARD 0
#endif

__kernel void colour_pack(__global const float* positions, __global const float* normals,
                          __global const uint* rows, __global float* out, const uint start, const uint n) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  const size_t v = rows[start + i];
  for (int k = 0; k < 3; ++k) {
    out[(size_t)i * 6 + k] = positions[v * 3 + k];
    out[(size_t)i * 6 + 3 + k] = normals[v * 3 + k];
  }
}

__kernel void colour_scatter(__global const float* in, __global const uint* rows, __global float* colours,
                             const uint start, const uint n) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  const size_t v = rows[start + i];
  for (int k = 0; k < 3; ++k) colours[v * 3 + k] = in[(size_t)i * 3 + k];
}

__kernel void colour_slice(__global const float* d_colours, __global const uint* rows, __global float* out,
                           const uint start, const uint n) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  const size_t v = rows[start + i];
  for (int k = 0; k < 3; ++k) {
    float g = d_colours[v * 3 + k];
#if CTRLAVATAR_MUTATE_BACKWARD
    if (k == 2) g = 0.0f;
#endif
    out[(size_t)i * 3 + k] = g;
  }
}
