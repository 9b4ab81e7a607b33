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

// The same answer as nearest_point (same distance expression, same tie rule: the lowest index
// among equal squared distances), searched through a uniform grid of cells instead of every point.
// The points are sorted by cell (ascending index within a cell); cell_start[c] .. cell_start[c+1]
// are cell c's entries of sorted_points / sorted_index. A query starts at its cell (clamped into
// the grid) and searches shells of cells r = 0, 1, 2, ... around it; after shell r every point not
// yet seen lies beyond one of the faces of the searched block, so it is at least `bound` away (the
// smallest distance from the query to an uncovered face plane). The search stops once the best
// distance is below that bound by more than `slack` (float rounding of the distances), or when the
// block covers the grid.
__kernel void nearest_point_grid(__global const float* queries, __global const float* sorted_points,
                                 __global const int* sorted_index, __global const uint* cell_start,
                                 const int dx, const int dy, const int dz, const float ox, const float oy,
                                 const float oz, const float h, const float slack, const uint nq,
                                 __global int* nearest, __global float* distance2) {
  const uint q = get_global_id(0);
  if (q >= nq) return;
  const float3 x = vload3(q, queries);
  const int cx = clamp((int)floor((x.x - ox) / h), 0, dx - 1);
  const int cy = clamp((int)floor((x.y - oy) / h), 0, dy - 1);
  const int cz = clamp((int)floor((x.z - oz) / h), 0, dz - 1);
  float best = INFINITY;
  int best_i = INT_MAX;
  const int max_r = max(dx, max(dy, dz));
  for (int r = 0; r <= max_r; ++r) {
    const int z0 = max(cz - r, 0), z1 = min(cz + r, dz - 1);
    const int y0 = max(cy - r, 0), y1 = min(cy + r, dy - 1);
    for (int iz = z0; iz <= z1; ++iz)
      for (int iy = y0; iy <= y1; ++iy) {
        // Inside the shell's y–z frame only its two x ends are new; on the frame, the whole row.
        const bool edge = abs(iz - cz) == r || abs(iy - cy) == r;
        const int step = edge ? 1 : max(2 * r, 1);
        for (int ix = cx - r; ix <= cx + r; ix += step) {
          if (ix < 0 || ix >= dx) continue;
          const int cell = (iz * dy + iy) * dx + ix;
          const uint end = cell_start[cell + 1];
          for (uint k = cell_start[cell]; k < end; ++k) {
            const float3 d = vload3(k, sorted_points) - x;
            const float d2 = dot(d, d);
            const int i = sorted_index[k];
            if (d2 < best || (d2 == best && i < best_i)) {
              best = d2;
              best_i = i;
            }
          }
        }
      }
    float bound = INFINITY;
    if (cx - r > 0) bound = fmin(bound, fmax(0.0f, x.x - (ox + (float)(cx - r) * h)));
    if (cx + r < dx - 1) bound = fmin(bound, fmax(0.0f, (ox + (float)(cx + r + 1) * h) - x.x));
    if (cy - r > 0) bound = fmin(bound, fmax(0.0f, x.y - (oy + (float)(cy - r) * h)));
    if (cy + r < dy - 1) bound = fmin(bound, fmax(0.0f, (oy + (float)(cy + r + 1) * h) - x.y));
    if (cz - r > 0) bound = fmin(bound, fmax(0.0f, x.z - (oz + (float)(cz - r) * h)));
    if (cz + r < dz - 1) bound = fmin(bound, fmax(0.0f, (oz + (float)(cz + r + 1) * h) - x.z));
    if (bound == INFINITY) break;  // the block covers the grid
#ifdef CTRLAVATAR_MUTATE_NEAREST_STOP
    if (best < INFINITY) break;  // tests: stop at the first shell with a point, proof unchecked
#endif
    if (best < INFINITY && sqrt(best) + slack < bound) break;
  }
  nearest[q] = best_i;
  distance2[q] = best;
}
