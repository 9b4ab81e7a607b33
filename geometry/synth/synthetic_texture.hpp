#pragma once
// Procedural colours with detail worth fitting, defined on the canonical clothed surface: skin
// (a tone with soft blotches), hair (cap and back of the head), eyes, brows and lips placed from
// the nose tip (the head's front-most point), a striped top with a logo on the
// chest and printed dots on the sleeves, denim trousers (twill and a side stripe), a tartan for
// garments from files. The same function gives vertex colours and a UV atlas (one square cell per
// pair of consecutive triangles: triangle 2k fills the cell's lower-left half, 2k+1 the
// upper-right, 1 px apart; every texel is coloured from its triangle's canonical 3D point, so
// bilinear lookups never mix triangles). Deterministic from the style (the seed's).
#include <cstdint>
#include <vector>

#include "geometry/body/body_model.hpp"
#include "geometry/synth/body_regions.hpp"
#include "geometry/synth/clothed_surface.hpp"

namespace ctrlavatar::geometry {

enum class SurfaceRegion : uint8_t { Skin, SkinHead, TopTorso, TopSleeve, Bottom, Garment };

struct TextureStyle {
  Eigen::Vector3d skin, hair, top, stripe, sleeve, dots, logo, bottom, side_stripe, tartan_a, tartan_b;
  double stripe_period = 0.05, stripe_phase = 0, dot_spacing = 0.03, twill_period = 0.006;
  static TextureStyle from_seed(uint64_t seed);
};

// Regions per surface vertex: skin (SkinHead where the head carries most weight), the layer named
// "top" (TopSleeve where the arms carry most weight), "trousers", other garments.
std::vector<SurfaceRegion> surface_regions(const ClothedSurface& surface, const BodyRegions& regions,
                                           const SkinningWeights& surface_weights);

class SyntheticTexture {
 public:
  SyntheticTexture(const BodyModel& body, const BodyRegions& regions, const TextureStyle& style);
  // Colour in [0, 1]^3 at a canonical point with its canonical normal.
  Eigen::Vector3d colour(const Eigen::Vector3d& p, const Eigen::Vector3d& n, SurfaceRegion region) const;

 private:
  const BodyRegions& regions_;
  TextureStyle style_;
  Eigen::Vector3d head_centre_, nose_, chest_, pelvis_;
  double crown_ = 0;
};

// 3 bytes (sRGB) per vertex.
std::vector<uint8_t> vertex_colours(const SyntheticTexture& texture, const Vertices& canonical,
                                    const Vertices& normals, const std::vector<SurfaceRegion>& regions);

struct UvAtlas {
  int width = 0, height = 0, cell = 0;
  std::vector<uint8_t> rgb;      // row-major, top row first
  std::vector<float> corner_uv;  // per triangle corner (u, v), OpenGL convention (v up): 6 per triangle
};

UvAtlas bake_pair_atlas(const SyntheticTexture& texture, const Vertices& canonical, const Vertices& normals,
                        const Triangles& triangles, const std::vector<SurfaceRegion>& regions,
                        int cell_pixels);

}  // namespace ctrlavatar::geometry
