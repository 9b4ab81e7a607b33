#pragma once
// A per-face texture atlas whose first mip levels do not bleed between faces (docs/formats.md,
// "The exported glb's atlas").
//
// Layout: the atlas is S × S texels, cut into a grid of n × n square cells of c texels (n = ⌈√F⌉,
// c = the largest multiple of 8 with n·c ≤ S); face f owns cell (f mod n, f div n). Its corners sit
// at the cell's texel positions (p, p), (c − p, p), (p, c − p) (x right, y down from the cell's
// top-left, p = padding ≥ 8). Every texel of the cell is coloured from face f only (texels outside
// the triangle take the colour of the nearest point of the triangle, by clamped barycentrics), so
//   - a 2^m × 2^m box of texels aligned to 2^m (mip level m ≤ 3) lies inside one cell (c is a
//     multiple of 8), hence averages one face's colours only;
//   - a bilinear lookup at level m anywhere inside the triangle reads texels within 2^m·1.5 texels
//     of it, inside the cell while p ≥ 1.5·2^m (p = 8 covers levels 0..2).
// One face per cell rather than synth's two (geometry/synth/synthetic_texture.hpp): a pair split by
// the cell's diagonal would mix both faces in every mip block along the diagonal.
//
// UVs in glTF's convention: u = X / S, v = Y / S with (X, Y) texel coordinates from the image's
// top-left corner (texel centres at +0.5); the rasterizer's is v_r = 1 − v.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include <Eigen/Core>

namespace ctrlavatar::geometry {

struct TextureAtlasLayout {
  int size = 0;      // S
  int cell = 0;      // c, a multiple of 8
  int padding = 0;   // p
  int per_row = 0;   // n
  size_t faces = 0;  // F
  // Texel coordinates (X, Y) of face f's corner k: 2 floats per corner, 6 per face.
  std::vector<double> corner_texel;
  // glTF UV (u, v) of face f's corner k.
  Eigen::Vector2d uv(size_t face, int corner) const;
};

// Throws std::invalid_argument when the faces do not fit S with cells of at least 2p + 8 texels
// (the message says which atlas size would).
TextureAtlasLayout face_atlas_layout(size_t faces, int size, int padding = 8);

// The smallest power of two in [256, 8192] whose cells are at least `min_cell` texels; 8192 if none.
int face_atlas_auto_size(size_t faces, int min_cell = 32);

// Bakes S × S × 3 bytes (row-major, top row first): each texel of face f's cell gets
// colour(f, b) at the clamped barycentrics b of the texel's centre (b ≥ 0, Σ b = 1), sRGB in [0, 1],
// rounded to 8 bits; texels outside every cell are `background`.
std::vector<uint8_t> bake_face_atlas(
    const TextureAtlasLayout& layout,
    const std::function<Eigen::Vector3d(size_t, const Eigen::Vector3d&)>& colour,
    const Eigen::Vector3d& background = Eigen::Vector3d::Constant(0.5));

}  // namespace ctrlavatar::geometry
