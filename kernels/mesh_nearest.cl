// Brute-force nearest point: for each query, the index of the closest point (ties: the lowest
// index, so results are deterministic). Used to carry per-vertex attributes (skinning weights,
// part labels, initial bones) to arbitrary points. O(queries x points); 16 points per step.
__kernel void nearest_point(__global const float* queries, __global const float* points, const uint nq,
                            const uint np, __global int* nearest, __global float* distance2) {
  const uint q = get_global_id(0);
  if (q >= nq) return;
  const float3 x = vload3(q, queries);
  float best = INFINITY;
  int best_i = -1;
  for (uint i = 0; i < np; ++i) {
    const float3 d = vload3(i, points) - x;
    const float d2 = dot(d, d);
    if (d2 < best) {
      best = d2;
      best_i = (int)i;
    }
  }
  nearest[q] = best_i;
  distance2[q] = best;
}
