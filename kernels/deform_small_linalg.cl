// 3x3 and 3x4 helpers shared by the deformer kernels (row-major; a 3x4 affine is 12 floats).
#ifndef CTRLAVATAR_SMALL_LINALG_CL
#define CTRLAVATAR_SMALL_LINALG_CL

inline float3 affine3(const float a[12], const float3 p) {
  return (float3)(a[0] * p.x + a[1] * p.y + a[2] * p.z + a[3], a[4] * p.x + a[5] * p.y + a[6] * p.z + a[7],
                  a[8] * p.x + a[9] * p.y + a[10] * p.z + a[11]);
}

// inv = m^-1; returns 0 (and leaves inv unset) for a (near) singular m.
inline int invert3(const float m[9], float inv[9]) {
  const float c0 = m[4] * m[8] - m[5] * m[7], c1 = m[5] * m[6] - m[3] * m[8], c2 = m[3] * m[7] - m[4] * m[6];
  const float det = m[0] * c0 + m[1] * c1 + m[2] * c2;
  if (!(fabs(det) > 1e-20f)) return 0;
  const float id = 1.0f / det;
  inv[0] = c0 * id;
  inv[1] = (m[2] * m[7] - m[1] * m[8]) * id;
  inv[2] = (m[1] * m[5] - m[2] * m[4]) * id;
  inv[3] = c1 * id;
  inv[4] = (m[0] * m[8] - m[2] * m[6]) * id;
  inv[5] = (m[2] * m[3] - m[0] * m[5]) * id;
  inv[6] = c2 * id;
  inv[7] = (m[1] * m[6] - m[0] * m[7]) * id;
  inv[8] = (m[0] * m[4] - m[1] * m[3]) * id;
  return 1;
}

inline float3 mat3_vec(const float m[9], const float3 v) {
  return (float3)(m[0] * v.x + m[1] * v.y + m[2] * v.z, m[3] * v.x + m[4] * v.y + m[5] * v.z,
                  m[6] * v.x + m[7] * v.y + m[8] * v.z);
}

inline float3 mat3t_vec(const float m[9], const float3 v) {
  return (float3)(m[0] * v.x + m[3] * v.y + m[6] * v.z, m[1] * v.x + m[4] * v.y + m[7] * v.z,
                  m[2] * v.x + m[5] * v.y + m[8] * v.z);
}

// Broyden's "good" update of an inverse Jacobian:
//   J^-1 += (dx - J^-1 dg) (dx^T J^-1) / (dx^T J^-1 dg)
inline void broyden_update(float Jinv[9], const float3 dx, const float3 dg) {
  const float3 jdg = mat3_vec(Jinv, dg);
  const float denom = dot(dx, jdg);
  if (!(fabs(denom) > 1e-30f)) return;
  const float3 u = (dx - jdg) / denom;
  const float3 vt = mat3t_vec(Jinv, dx);
  Jinv[0] += u.x * vt.x; Jinv[1] += u.x * vt.y; Jinv[2] += u.x * vt.z;
  Jinv[3] += u.y * vt.x; Jinv[4] += u.y * vt.y; Jinv[5] += u.y * vt.z;
  Jinv[6] += u.z * vt.x; Jinv[7] += u.z * vt.y; Jinv[8] += u.z * vt.z;
}

#endif
