#pragma once
// The texture stage's ground truth: a scan rendered from the reference's four views (front, back,
// left, right: orthographic about the vertical axis, REFERENCE.md "Texture stage"), unlit albedo
// on a white background, by the same rasterizer that renders the avatar. A scan brings its colour
// as vertex colours (PLY) or as a texture through its UVs (OBJ + image): the texture wins when both
// are present (it is the finer of the two).
#include <cstdint>
#include <string>
#include <vector>

#include "geometry/io/image_io.hpp"
#include "geometry/mesh/triangle_mesh.hpp"
#include "host/ocl/context.hpp"
#include "render/camera.hpp"
#include "render/rasterizer.hpp"

namespace ctrlavatar::render {

// The four views (reference_views order: front, back, left, right) centred on the box [lo, hi]
// (metres), `resolution`² pixels. half_window > 0: the image spans ±half_window m (the reference:
// 1); 0: fitted to the box, 1.05 × its largest half extent, so the whole subject is in every view.
std::vector<Camera> texture_views(const float lo[3], const float hi[3], int resolution,
                                  double half_window = 0.0);

struct GroundTruth {
  std::vector<Camera> cameras;
  std::vector<float> images;  // views×H×W×3 in [0, 1]
  std::vector<int32_t> ids;   // views×H×W, −1 where the scan is not (the metrics' coverage)
};

// Renders `scan` from `cameras`: with `texture` (not empty) through the scan's uvs, else its vertex
// colours. Throws std::invalid_argument naming what is missing (no colours and no texture; a
// texture but no uvs).
GroundTruth render_scan(ocl::Context& ctx, const geometry::TriangleMesh& scan,
                        const std::vector<Camera>& cameras, const RasterTexture& texture = {},
                        const std::vector<float>& background = {1.0f, 1.0f, 1.0f});

// The same for a scan whose texture is its texture_path (read here; LoadError names the file).
GroundTruth render_scan_file_texture(ocl::Context& ctx, const geometry::TriangleMesh& scan,
                                     const std::vector<Camera>& cameras);

}  // namespace ctrlavatar::render
