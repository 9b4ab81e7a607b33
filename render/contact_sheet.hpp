#pragma once
// A contact sheet: one front view per frame of vertex-coloured meshes, in a grid, all at one scale
// (so a squat reads as a squat), by a small host z-buffer rasterizer with Lambert shading. For
// people checking synthetic subjects by eye (`ctrlavatar synth`), not the method's renderer.
#include <cstdint>
#include <string>
#include <vector>

#include "geometry/body/body_model.hpp"
#include "render/preview.hpp"

namespace ctrlavatar {

struct SheetTile {
  geometry::Vertices vertices;  // model frame
  geometry::Triangles triangles;
  std::vector<uint8_t> colours;  // 3 per vertex
};

struct SheetLayout {
  int tile_width = 192, tile_height = 288, columns = 4;
  Eigen::Vector3d up = Eigen::Vector3d::UnitY(), front = Eigen::Vector3d::UnitZ(),
                  left = Eigen::Vector3d::UnitX();
};

geometry::PreviewImage contact_sheet(const std::vector<SheetTile>& tiles, const SheetLayout& layout);

}  // namespace ctrlavatar
