#pragma once
// A float64 host reference of the skinning grid's trilinear LBS (same conventions as
// kernels/deform_skinning_grid.cl) and a Newton root solver on it, for the deformer tests.
#include <Eigen/Dense>

#include <cmath>
#include <vector>

#include "geometry/deform/skinning_grid.hpp"

namespace ctrlavatar::test {

struct HostGrid {
  geometry::GridSpec spec;
  std::vector<double> A;  // nodes x 12

  // y = A(x)[x; 1]; J = dy/dx. `inside` as the kernel defines it.
  Eigen::Vector3d eval(const Eigen::Vector3d& x, Eigen::Matrix3d* J = nullptr, bool* inside = nullptr) const {
    const int n[3] = {spec.nx, spec.ny, spec.nz};
    double u[3], f[3], du[3];
    int i0[3];
    bool in = true;
    for (int k = 0; k < 3; ++k) {
      const double scale = double(n[k] - 1) / (double(spec.hi[k]) - double(spec.lo[k]));
      u[k] = (x[k] - double(spec.lo[k])) * scale;
      in = in && u[k] >= 0 && u[k] <= n[k] - 1;
      du[k] = scale;
    }
    for (int k = 0; k < 3; ++k) {
      if (!in) du[k] = 0;
      u[k] = std::min(std::max(u[k], 0.0), double(n[k] - 1));
      i0[k] = std::min(int(std::floor(u[k])), n[k] - 2);
      f[k] = u[k] - i0[k];
    }
    double a[12] = {0}, da[3][12] = {{0}};
    for (int c = 0; c < 8; ++c) {
      const int cx = c & 1, cy = (c >> 1) & 1, cz = (c >> 2) & 1;
      const double wx = cx ? f[0] : 1 - f[0], wy = cy ? f[1] : 1 - f[1], wz = cz ? f[2] : 1 - f[2];
      const double t = wx * wy * wz;
      const double dt[3] = {(cx ? 1 : -1) * wy * wz * du[0], wx * (cy ? 1 : -1) * wz * du[1],
                            wx * wy * (cz ? 1 : -1) * du[2]};
      const size_t v = (size_t(i0[2] + cz) * n[1] + size_t(i0[1] + cy)) * n[0] + size_t(i0[0] + cx);
      for (int e = 0; e < 12; ++e) {
        a[e] += t * A[12 * v + e];
        for (int m = 0; m < 3; ++m) da[m][e] += dt[m] * A[12 * v + e];
      }
    }
    Eigen::Vector3d y;
    for (int r = 0; r < 3; ++r)
      y[r] = a[4 * r] * x[0] + a[4 * r + 1] * x[1] + a[4 * r + 2] * x[2] + a[4 * r + 3];
    if (J)
      for (int r = 0; r < 3; ++r)
        for (int m = 0; m < 3; ++m)
          (*J)(r, m) = a[4 * r + m] + da[m][4 * r] * x[0] + da[m][4 * r + 1] * x[1] +
                       da[m][4 * r + 2] * x[2] + da[m][4 * r + 3];
    if (inside) *inside = in;
    return y;
  }

  // Newton from x0 on eval(x) = target, to 1e-13.
  Eigen::Vector3d solve(const Eigen::Vector3d& target, Eigen::Vector3d x) const {
    for (int it = 0; it < 60; ++it) {
      Eigen::Matrix3d J;
      const Eigen::Vector3d g = eval(x, &J) - target;
      if (g.norm() < 1e-13) break;
      x -= J.partialPivLu().solve(g);
    }
    return x;
  }
};

}  // namespace ctrlavatar::test
