#pragma once
// Closed, outward-oriented meshes of analytic shapes with known insides: for tests, benchmarks and
// synthetic subjects. Counter-clockwise seen from outside; no duplicate vertices.
#include "geometry/mesh/triangle_mesh.hpp"

namespace ctrlavatar::geometry {

// A UV sphere about the origin (poles on z); with_attributes adds unit normals and colours that
// follow the position (red = (x + 1)/2, green = (y + 1)/2, blue = 200) for checks of interpolation.
TriangleMesh uv_sphere(double radius, int rings, int segments, bool with_attributes = false);

// A torus about the z axis: ring radius R, tube radius r, nu x nv quads.
TriangleMesh torus(double R, double r, int nu, int nv);

}  // namespace ctrlavatar::geometry
