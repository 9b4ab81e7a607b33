#include "geometry/mesh/texture_atlas.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace ctrlavatar::geometry {

Eigen::Vector2d TextureAtlasLayout::uv(size_t face, int corner) const {
  const size_t i = 6 * face + 2 * static_cast<size_t>(corner);
  return {corner_texel[i] / size, corner_texel[i + 1] / size};
}

namespace {
int grid_side(size_t faces) {
  int n = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(faces))));
  while (static_cast<size_t>(n) * static_cast<size_t>(n) < faces) ++n;
  return std::max(n, 1);
}
int cell_for(size_t faces, int size) { return (size / grid_side(faces)) / 8 * 8; }
}  // namespace

int face_atlas_auto_size(size_t faces, int min_cell) {
  for (int s = 256; s <= 8192; s *= 2)
    if (cell_for(faces, s) >= min_cell) return s;
  return 8192;
}

TextureAtlasLayout face_atlas_layout(size_t faces, int size, int padding) {
  if (faces == 0) throw std::invalid_argument("atlas: the mesh has no faces");
  if (size <= 0 || size > 16384)
    throw std::invalid_argument("atlas size: " + std::to_string(size) + " is not in [1, 16384]");
  if (padding < 1) throw std::invalid_argument("atlas padding: must be at least 1 texel");
  TextureAtlasLayout l;
  l.size = size;
  l.padding = padding;
  l.faces = faces;
  l.per_row = grid_side(faces);
  l.cell = cell_for(faces, size);
  if (l.cell < 2 * padding + 8) {
    int need = size;
    while (cell_for(faces, need) < 2 * padding + 8 && need < (1 << 15)) need *= 2;
    throw std::invalid_argument("atlas size: " + std::to_string(faces) + " faces need cells of at least " +
                                std::to_string(2 * padding + 8) + " texels; " + std::to_string(size) +
                                " gives " + std::to_string(l.cell) + " (try " + std::to_string(need) + ")");
  }
  l.corner_texel.resize(6 * faces);
  const double c = l.cell, p = padding;
  for (size_t f = 0; f < faces; ++f) {
    const double x0 = static_cast<double>(f % static_cast<size_t>(l.per_row)) * c,
                 y0 = static_cast<double>(f / static_cast<size_t>(l.per_row)) * c;
    const double xy[6] = {x0 + p, y0 + p, x0 + c - p, y0 + p, x0 + p, y0 + c - p};
    std::copy(xy, xy + 6, l.corner_texel.begin() + static_cast<std::ptrdiff_t>(6 * f));
  }
  return l;
}

std::vector<uint8_t> bake_face_atlas(
    const TextureAtlasLayout& l, const std::function<Eigen::Vector3d(size_t, const Eigen::Vector3d&)>& colour,
    const Eigen::Vector3d& background) {
  const size_t S = static_cast<size_t>(l.size);
  auto to_byte = [](double v) { return static_cast<uint8_t>(std::lround(std::clamp(v, 0.0, 1.0) * 255.0)); };
  std::vector<uint8_t> rgb(S * S * 3);
  for (size_t i = 0; i < S * S; ++i)
    for (int k = 0; k < 3; ++k) rgb[3 * i + static_cast<size_t>(k)] = to_byte(background[k]);
  const int c = l.cell;
  for (size_t f = 0; f < l.faces; ++f) {
    const double* t = &l.corner_texel[6 * f];
    const int x0 = static_cast<int>(f % static_cast<size_t>(l.per_row)) * c,
              y0 = static_cast<int>(f / static_cast<size_t>(l.per_row)) * c;
    // The right-angled corner is t[0..1]; legs along +x (corner 1) and +y (corner 2), both of
    // length L = c − 2p, so b1 = (X − x_a) / L, b2 = (Y − y_a) / L before clamping.
    const double L = t[2] - t[0];
    for (int y = y0; y < y0 + c; ++y)
      for (int x = x0; x < x0 + c; ++x) {
        double b1 = (x + 0.5 - t[0]) / L, b2 = (y + 0.5 - t[1]) / L;
        b1 = std::max(b1, 0.0);
        b2 = std::max(b2, 0.0);
        if (b1 + b2 > 1.0) {
          // Nearest point on the hypotenuse b1 + b2 = 1 (the legs are equal, so in (b1, b2) it is
          // the orthogonal projection), clamped to its ends.
          const double d = (b1 + b2 - 1.0) / 2.0;
          b1 = std::clamp(b1 - d, 0.0, 1.0);
          b2 = 1.0 - b1;
        }
        const Eigen::Vector3d col = colour(f, Eigen::Vector3d(1.0 - b1 - b2, b1, b2));
        uint8_t* px = &rgb[(static_cast<size_t>(y) * S + static_cast<size_t>(x)) * 3];
        for (int k = 0; k < 3; ++k) px[k] = to_byte(col[k]);
      }
  }
  return rgb;
}

}  // namespace ctrlavatar::geometry
