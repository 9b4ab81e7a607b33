// Adam with bias correction and global gradient-norm clipping (nn/optimizer.cpp).
//
// The clip factor is computed on the device from the deterministic sum of squares of all
// gradients (host/ocl/reduce.hpp), so a step needs no host round trip:
//   c = max_norm > 0 ? min(1, max_norm / (sqrt(sumsq) + 1e-6)) : 1,   g = c·grad
//   m = β1·m + (1−β1)·g,  v = β2·v + (1−β2)·g²
//   p −= lr · (m / bc1) / (sqrt(v / bc2) + ε),   bc1 = 1 − β1^t, bc2 = 1 − β2^t
// One launch per parameter group range [off, off + n) with that group's learning rate.
#include "common.cl"

__kernel void nn_adam_step(__global float* params, __global const float* grads, __global float* m,
                           __global float* v, __global const float* sumsq, const uint off, const uint n,
                           const float lr, const float beta1, const float beta2, const float eps,
                           const float bc1, const float bc2, const float max_norm) {
  const uint gid = get_global_id(0);
  if (gid >= n) return;
  const uint i = off + gid;
  float c = 1.0f;
  if (max_norm > 0.0f) c = fmin(1.0f, max_norm / (sqrt(sumsq[0]) + 1e-6f));
  const float g = c * grads[i];
  const float mi = beta1 * m[i] + (1.0f - beta1) * g;
  const float vi = beta2 * v[i] + (1.0f - beta2) * g * g;
  m[i] = mi;
  v[i] = vi;
  params[i] -= lr * (mi / bc1) / (sqrt(vi / bc2) + eps);
}
