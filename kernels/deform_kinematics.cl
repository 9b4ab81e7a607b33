// Forward kinematics on the device: per pose, Rodrigues for every joint's local rotation, the
// chain of local matrices in parents-first order, and the skinning transforms
//   world_j = (parent < 0 ? root_frame_j : world_parent) * [R(aa_j) * diag(s_j) | t_j]
//   T_j     = world * world_j * inverse_bind_j         (3x4 row-major out, 12 floats)
// The pose's rotation replaces the joint's rest rotation (the glTF and SMPL-X convention); the
// host composes relative rotations before upload. One work-item per pose: the chain is serial.
// 4x4 matrices are row-major, 16 floats.
#include "common.cl"

// Rodrigues' formula; a Taylor expansion keeps it exact near zero.
inline void rodrigues(const float3 r, float R[9]) {
  const float t2 = dot(r, r);
  float s, c1;  // sin(t)/t and (1 - cos t)/t^2
  if (t2 < 1e-8f) {
    s = 1.0f - t2 / 6.0f;
    c1 = 0.5f - t2 / 24.0f;
  } else {
    const float t = sqrt(t2);
    s = sin(t) / t;
    c1 = (1.0f - cos(t)) / t2;
  }
  R[0] = 1.0f - c1 * (r.y * r.y + r.z * r.z);
  R[1] = c1 * r.x * r.y - s * r.z;
  R[2] = c1 * r.x * r.z + s * r.y;
  R[3] = c1 * r.x * r.y + s * r.z;
  R[4] = 1.0f - c1 * (r.x * r.x + r.z * r.z);
  R[5] = c1 * r.y * r.z - s * r.x;
  R[6] = c1 * r.x * r.z - s * r.y;
  R[7] = c1 * r.y * r.z + s * r.x;
  R[8] = 1.0f - c1 * (r.x * r.x + r.y * r.y);
}

// c = a * b for affine 3x4 matrices (implicit last row 0 0 0 1).
inline void affine_mul(const float* a, const float* b, float* c) {
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) c[4 * r + k] = a[4 * r] * b[k] + a[4 * r + 1] * b[4 + k] + a[4 * r + 2] * b[8 + k];
    c[4 * r + 3] = a[4 * r] * b[3] + a[4 * r + 1] * b[7] + a[4 * r + 2] * b[11] + a[4 * r + 3];
  }
}

// axis_angle: poses x J x 3; rest_translation, rest_scale: J x 3; parents: J (-1 for roots);
// order: the J joint indices with every parent before its children;
// root_frame, inverse_bind: J x 12; world: poses x 12; joint_world (scratch and output): poses x J x 12;
// transforms: poses x J x 12.
__kernel void fk_skinning_transforms(__global const float* axis_angle, __global const float* rest_translation,
                                     __global const float* rest_scale, __global const int* parents,
                                     __global const int* order,
                                     __global const float* root_frame, __global const float* inverse_bind,
                                     __global const float* world, const uint J, const uint poses,
                                     __global float* joint_world, __global float* transforms) {
  const uint b = get_global_id(0);
  if (b >= poses) return;
  float w[12];
  for (int k = 0; k < 12; ++k) w[k] = world[12 * b + k];
  for (uint q = 0; q < J; ++q) {
    const uint j = (uint)order[q];
    float R[9];
    rodrigues(vload3(b * J + j, axis_angle), R);
    const float3 s = vload3(j, rest_scale);
    const float3 t = vload3(j, rest_translation);
    const float local_m[12] = {R[0] * s.x, R[1] * s.y, R[2] * s.z, t.x, R[3] * s.x, R[4] * s.y,
                             R[5] * s.z, t.y, R[6] * s.x, R[7] * s.y, R[8] * s.z, t.z};
    float parent_m[12];
    const int p = parents[j];
    for (int k = 0; k < 12; ++k)
      parent_m[k] = p < 0 ? root_frame[12 * j + k] : joint_world[((size_t)b * J + (uint)p) * 12 + k];
    float wj[12];
    affine_mul(parent_m, local_m, wj);
    for (int k = 0; k < 12; ++k) joint_world[((size_t)b * J + j) * 12 + k] = wj[k];
    float ib[12], tmp[12], out[12];
    for (int k = 0; k < 12; ++k) ib[k] = inverse_bind[12 * j + k];
    affine_mul(wj, ib, tmp);
    affine_mul(w, tmp, out);
    for (int k = 0; k < 12; ++k) transforms[((size_t)b * J + j) * 12 + k] = out[k];
  }
  // joint_world holds the chain without `world`; apply it last so children above used the chain.
  for (uint j = 0; j < J; ++j) {
    float wj[12], out[12];
    for (int k = 0; k < 12; ++k) wj[k] = joint_world[((size_t)b * J + j) * 12 + k];
    affine_mul(w, wj, out);
    for (int k = 0; k < 12; ++k) joint_world[((size_t)b * J + j) * 12 + k] = out[k];
  }
}
