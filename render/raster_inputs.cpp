// Scan mesh and texture image to rasterizer inputs (see raster_inputs.hpp).
#include "render/raster_inputs.hpp"

#include <stdexcept>

namespace ctrlavatar::render {

RasterMesh raster_mesh(const geometry::TriangleMesh& mesh) {
  RasterMesh r;
  r.positions = mesh.positions;
  r.triangles = mesh.triangles;
  r.uvs = mesh.uvs;
  if (!mesh.colors.empty()) {
    r.channels = 3;
    r.attributes.resize(mesh.colors.size());
    for (size_t i = 0; i < mesh.colors.size(); ++i)
      r.attributes[i] = static_cast<float>(mesh.colors[i]) / 255.0f;
  }
  r.validate();
  return r;
}

RasterTexture raster_texture(const geometry::RgbImage& image) {
  if (image.width <= 0 || image.height <= 0 ||
      image.rgb.size() != static_cast<size_t>(image.width) * static_cast<size_t>(image.height) * 3)
    throw std::invalid_argument("raster texture: image of " + std::to_string(image.width) + "x" +
                                std::to_string(image.height) + " has " + std::to_string(image.rgb.size()) +
                                " bytes");
  RasterTexture t;
  t.width = image.width, t.height = image.height, t.channels = 3;
  t.texels.resize(image.rgb.size());
  for (size_t i = 0; i < image.rgb.size(); ++i) t.texels[i] = static_cast<float>(image.rgb[i]) / 255.0f;
  return t;
}

}  // namespace ctrlavatar::render
