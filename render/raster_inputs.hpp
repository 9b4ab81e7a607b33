#pragma once
// Rasterizer inputs from what the readers return: a scan mesh (OBJ, PLY, glTF as TriangleMesh)
// and its texture image. Conventions already agree: TriangleMesh's uvs have v up (OpenGL) and
// RgbImage's row 0 is the top, as the rasterizer's texture.
#include "geometry/io/image_io.hpp"
#include "geometry/mesh/triangle_mesh.hpp"
#include "render/rasterizer.hpp"

namespace ctrlavatar::render {

// Positions, triangles and uvs as they are; the channels are the vertex colours in [0, 1] (sRGB
// values / 255, 3 channels) when the mesh has them, else none.
RasterMesh raster_mesh(const geometry::TriangleMesh& mesh);

// An 8-bit RGB image as a 3-channel float texture in [0, 1].
RasterTexture raster_texture(const geometry::RgbImage& image);

}  // namespace ctrlavatar::render
