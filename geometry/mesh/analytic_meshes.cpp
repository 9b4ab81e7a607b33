#include "geometry/mesh/analytic_meshes.hpp"

#include <cmath>
#include <cstdint>

namespace ctrlavatar::geometry {

TriangleMesh uv_sphere(double radius, int rings, int segments, bool with_attributes) {
  TriangleMesh m;
  // One vertex at each pole, `segments` on each of the rings - 1 latitude circles between.
  auto add = [&](double th, double ph) {
    const double x = std::sin(th) * std::cos(ph), y = std::sin(th) * std::sin(ph), z = std::cos(th);
    m.positions.insert(m.positions.end(), {float(radius * x), float(radius * y), float(radius * z)});
    if (with_attributes) {
      m.normals.insert(m.normals.end(), {float(x), float(y), float(z)});
      m.colors.insert(m.colors.end(), {std::uint8_t(127.5 * (x + 1)), std::uint8_t(127.5 * (y + 1)), 200});
    }
  };
  add(0, 0);
  for (int i = 1; i < rings; ++i)
    for (int j = 0; j < segments; ++j) add(M_PI * i / rings, 2 * M_PI * j / segments);
  add(M_PI, 0);
  const auto south = std::uint32_t(m.vertex_count() - 1);
  auto id = [&](int i, int j) {
    if (i == 0) return std::uint32_t(0);
    if (i == rings) return south;
    return std::uint32_t(1 + (i - 1) * segments + (j % segments));
  };
  for (int i = 0; i < rings; ++i)
    for (int j = 0; j < segments; ++j) {
      if (i > 0) m.triangles.insert(m.triangles.end(), {id(i, j), id(i + 1, j), id(i, j + 1)});
      if (i + 1 < rings)
        m.triangles.insert(m.triangles.end(), {id(i, j + 1), id(i + 1, j), id(i + 1, j + 1)});
    }
  return m;
}

TriangleMesh torus(double R, double r, int nu, int nv) {
  TriangleMesh m;
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const double u = 2 * M_PI * i / nu, v = 2 * M_PI * j / nv;
      m.positions.insert(m.positions.end(),
                         {float((R + r * std::cos(v)) * std::cos(u)),
                          float((R + r * std::cos(v)) * std::sin(u)), float(r * std::sin(v))});
    }
  auto id = [&](int i, int j) { return std::uint32_t((i % nu) * nv + (j % nv)); };
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      m.triangles.insert(m.triangles.end(), {id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.triangles.insert(m.triangles.end(), {id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  return m;
}

}  // namespace ctrlavatar::geometry
