#include "render/ground_truth.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "render/raster_inputs.hpp"

namespace ctrlavatar::render {

std::vector<Camera> texture_views(const float lo[3], const float hi[3], int resolution, double half_window) {
  if (resolution <= 0) throw std::invalid_argument("texture views: resolution " + std::to_string(resolution));
  Eigen::Vector3d centre;
  double half = 0;
  for (int k = 0; k < 3; ++k) {
    if (!std::isfinite(lo[k]) || !std::isfinite(hi[k]) || hi[k] < lo[k])
      throw std::invalid_argument("texture views: the box is empty or not finite");
    centre[k] = 0.5 * (double(lo[k]) + double(hi[k]));
    half = std::max(half, 0.5 * (double(hi[k]) - double(lo[k])));
  }
  if (half_window <= 0) half_window = 1.05 * std::max(half, 1e-3);
  // Far enough that the near plane never cuts the subject.
  return reference_views(centre, resolution, half_window, 10.0 + 4.0 * half);
}

GroundTruth render_scan(ocl::Context& ctx, const geometry::TriangleMesh& scan,
                        const std::vector<Camera>& cameras, const RasterTexture& texture,
                        const std::vector<float>& background) {
  RasterMesh mesh = raster_mesh(scan);
  Rasterizer raster(ctx);
  if (!texture.empty()) {
    if (scan.uvs.empty()) throw std::invalid_argument("scan: a texture is given but the mesh has no uvs");
    if (texture.channels != 3)
      throw std::invalid_argument("scan texture: " + std::to_string(texture.channels) +
                                  " channels, needs 3 (RGB)");
    mesh.channels = 0;  // the texture is the colour
    mesh.attributes.clear();
    raster.set_mesh(mesh);
    raster.set_texture(texture);
  } else {
    if (mesh.channels != 3) throw std::invalid_argument("scan: neither vertex colours nor a texture");
    raster.set_mesh(mesh);
  }
  const RasterImages r = raster.render(cameras, background);
  return {cameras, r.image, r.ids};
}

GroundTruth render_scan_file_texture(ocl::Context& ctx, const geometry::TriangleMesh& scan,
                                     const std::vector<Camera>& cameras) {
  if (scan.texture_path.empty()) return render_scan(ctx, scan, cameras);
  return render_scan(ctx, scan, cameras, raster_texture(geometry::read_rgb_image(scan.texture_path)));
}

}  // namespace ctrlavatar::render
