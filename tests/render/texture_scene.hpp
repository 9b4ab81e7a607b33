#pragma once
// The small texture scene shared by the texture step test and its thread-count probe (same
// generator, same bits): a sphere "posed" by a rotation and a shift, four odd-sized views, random
// targets, and a small colour network of the reference's shape.
#include <cmath>
#include <cstdint>
#include <vector>

#include "geometry/mesh/analytic_meshes.hpp"
#include "geometry/mesh/mesh.hpp"
#include "render/color_field.hpp"
#include "render/ground_truth.hpp"
#include "render/texture_step.hpp"
#include "tests/support/test_context.hpp"

namespace ctrlavatar::test {

// The reference's colour network shape, small: PE₂ of six inputs (30), 6 × 40, skip at 3, sigmoid.
inline nn::MlpConfig small_config() {
  nn::MlpConfig c = render::ColourField::load_config(CTRLAVATAR_SOURCE_DIR "/nn/configs/colour.json");
  c.hidden = 40;
  c.frequencies = 2;
  return c;
}

struct Scene {
  std::vector<float> x, n, posed;
  std::vector<uint32_t> tris;
  render::TextureFrame frame;
};

// A small sphere with a smaller one inside it (seen by no view: a texture step must leave its
// vertices out), "posed" by a rotation and a shift; 4 odd-sized views; random targets.
inline Scene make_scene(int resolution = 19) {
  Scene s;
  auto m = geometry::uv_sphere(0.45, 7, 11);
  const auto inner = geometry::uv_sphere(0.2, 5, 7);
  const uint32_t offset = uint32_t(m.vertex_count());
  m.positions.insert(m.positions.end(), inner.positions.begin(), inner.positions.end());
  for (uint32_t t : inner.triangles) m.triangles.push_back(t + offset);
  s.x = m.positions;
  s.tris = m.triangles;
  geometry::Vertices V(long(m.vertex_count()), 3);
  geometry::Triangles T(long(m.triangle_count()), 3);
  for (size_t i = 0; i < m.vertex_count(); ++i)
    for (int k = 0; k < 3; ++k) V(long(i), k) = m.positions[3 * i + k];
  for (size_t i = 0; i < m.triangle_count(); ++i)
    for (int k = 0; k < 3; ++k) T(long(i), k) = int32_t(m.triangles[3 * i + k]);
  const auto N = geometry::vertex_normals(V, T);
  const double a = 0.4;
  for (size_t i = 0; i < m.vertex_count(); ++i) {
    for (int k = 0; k < 3; ++k) s.n.push_back(float(N(long(i), k)));
    const double px = V(long(i), 0), py = V(long(i), 1), pz = V(long(i), 2);
    s.posed.insert(s.posed.end(), {float(std::cos(a) * px + std::sin(a) * pz + 0.05), float(py - 0.03),
                                   float(-std::sin(a) * px + std::cos(a) * pz)});
  }
  const float lo[3] = {-0.5f, -0.5f, -0.5f}, hi[3] = {0.5f, 0.5f, 0.5f};
  s.frame.cameras = render::texture_views(lo, hi, resolution);
  s.frame.positions = s.posed;
  s.frame.images = test::random_floats(4 * size_t(resolution) * resolution * 3, 5, 0.02f, 0.98f);
  s.frame.name = "random";
  return s;
}

}  // namespace ctrlavatar::test
