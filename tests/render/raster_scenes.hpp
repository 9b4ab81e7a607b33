#pragma once
// Scenes shared by the rasterizer test and its thread-count probe (same generator, same bits).
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "render/camera.hpp"
#include "render/rasterizer.hpp"

namespace ctrlavatar::test {

// A soup of `n` random triangles of size ~`size` m in the box [-0.6, 0.6]^3, with C random
// channels and random uvs in [0, 1]^2 per vertex (vertices not shared) plus a fan of shared ones.
inline render::RasterMesh random_soup(size_t n, int C, unsigned seed, float size = 0.25f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> box(-0.6f, 0.6f), off(-1.0f, 1.0f), unit(0.02f, 0.98f),
      val(-1.0f, 1.0f);
  render::RasterMesh m;
  m.channels = C;
  for (size_t t = 0; t < n; ++t) {
    const float cx = box(rng), cy = box(rng), cz = box(rng);
    for (int i = 0; i < 3; ++i) {
      m.positions.insert(m.positions.end(),
                         {cx + size * off(rng), cy + size * off(rng), cz + size * off(rng)});
      m.uvs.insert(m.uvs.end(), {unit(rng), unit(rng)});
      for (int k = 0; k < C; ++k) m.attributes.push_back(val(rng));
      m.triangles.push_back(static_cast<uint32_t>(3 * t + i));
    }
  }
  // A shared-vertex fan (each vertex in several triangles: the backward's per-vertex sums).
  const uint32_t base = static_cast<uint32_t>(m.vertex_count());
  m.positions.insert(m.positions.end(), {0.1f, 0.05f, 0.7f});
  m.uvs.insert(m.uvs.end(), {0.5f, 0.5f});
  for (int k = 0; k < C; ++k) m.attributes.push_back(val(rng));
  const int spokes = 9;
  for (int s = 0; s < spokes; ++s) {
    const float a = 6.2831853f * s / spokes;
    m.positions.insert(m.positions.end(), {0.1f + 0.4f * std::cos(a), 0.05f + 0.4f * std::sin(a), 0.65f});
    m.uvs.insert(m.uvs.end(), {0.5f + 0.4f * std::cos(a), 0.5f + 0.4f * std::sin(a)});
    for (int k = 0; k < C; ++k) m.attributes.push_back(val(rng));
  }
  for (int s = 0; s < spokes; ++s)
    m.triangles.insert(m.triangles.end(), {base, base + 1 + s, base + 1 + (s + 1) % spokes});
  return m;
}

inline render::RasterTexture random_texture(int w, int h, int c, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> val(0.05f, 1.0f);
  render::RasterTexture t;
  t.width = w, t.height = h, t.channels = c;
  t.texels.resize(static_cast<size_t>(w) * h * c);
  for (auto& v : t.texels) v = val(rng);
  return t;
}

// Odd sizes; an orthographic reference view, two perspective ones (one close enough that
// triangles cross its near plane).
inline std::vector<render::Camera> mixed_cameras(int w, int h) {
  std::vector<render::Camera> c;
  const auto ref = render::reference_views(Eigen::Vector3d::Zero(), w, 0.9);
  render::Camera o = ref[2];
  o.height = h, o.cy = 0.5 * (h - 1);
  c.push_back(o);
  c.push_back(
      render::perspective_camera(w, h, 50.0, Eigen::Vector3d(0.4, 0.3, 2.5), Eigen::Vector3d::Zero()));
  render::Camera close =
      render::perspective_camera(w, h, 70.0, Eigen::Vector3d(0.05, -0.1, 0.45), Eigen::Vector3d::Zero());
  close.near = 0.05;
  c.push_back(close);
  return c;
}

// FNV-1a over the bytes of a vector (the probe and the test compare these).
template <class T>
inline uint64_t fnv(const std::vector<T>& v, uint64_t h = 1469598103934665603ull) {
  const auto* p = reinterpret_cast<const unsigned char*>(v.data());
  for (size_t i = 0; i < v.size() * sizeof(T); ++i) h = (h ^ p[i]) * 1099511628211ull;
  return h;
}

}  // namespace ctrlavatar::test
