// Shared helpers for every kernel file. Valid OpenCL C 1.2 on its own.
#ifndef CTRLAVATAR_COMMON_CL
#define CTRLAVATAR_COMMON_CL

#define CTRLAVATAR_CAT_(a, b) a##b
#define CTRLAVATAR_CAT(a, b) CTRLAVATAR_CAT_(a, b)

// Sum of the lanes of a float16 in a fixed order (deterministic).
inline float hsum16(float16 v) {
  float8 a = v.lo + v.hi;
  float4 b = a.lo + a.hi;
  float2 c = b.lo + b.hi;
  return c.x + c.y;
}

inline float hmax16(float16 v) {
  float8 a = fmax(v.lo, v.hi);
  float4 b = fmax(a.lo, a.hi);
  float2 c = fmax(b.lo, b.hi);
  return fmax(c.x, c.y);
}

#endif
