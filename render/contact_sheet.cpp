#include "render/contact_sheet.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace ctrlavatar {

geometry::PreviewImage contact_sheet(const std::vector<SheetTile>& tiles, const SheetLayout& L) {
  const int cols = std::max(1, std::min(L.columns, static_cast<int>(tiles.size())));
  const int rows =
      static_cast<int>((tiles.size() + static_cast<size_t>(cols) - 1) / static_cast<size_t>(cols));
  geometry::PreviewImage img;
  img.width = cols * L.tile_width;
  img.height = std::max(1, rows) * L.tile_height;
  img.rgb.assign(static_cast<size_t>(img.width) * static_cast<size_t>(img.height) * 3, 255);
  if (tiles.empty()) return img;
  // Camera axes: screen x = the body's left (as the preview: the viewer faces the body), y = up,
  // depth = front (towards the camera).
  auto project = [&](const Eigen::Vector3d& p) {
    return Eigen::Vector3d(p.dot(L.left), p.dot(L.up), p.dot(L.front));
  };
  double extent = 1e-9;
  for (const auto& t : tiles) {
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = Eigen::Vector3d::Constant(-1e300);
    for (Eigen::Index i = 0; i < t.vertices.rows(); ++i) {
      const Eigen::Vector3d c = project(t.vertices.row(i).transpose());
      lo = lo.cwiseMin(c), hi = hi.cwiseMax(c);
    }
    extent = std::max({extent, (hi.x() - lo.x()) / L.tile_width, (hi.y() - lo.y()) / L.tile_height});
  }
  const double ppm = 0.92 / extent;  // pixels per model unit, shared by every tile
  geometry::PreviewShading shading;
  shading.light = Eigen::Vector3d(0.3, 0.6, 1.0).normalized();
  shading.ambient = 0.3;
  shading.interpolate_colours = true;
  std::vector<double> depth(static_cast<size_t>(img.width) * static_cast<size_t>(img.height),
                            -std::numeric_limits<double>::infinity());
  for (size_t ti = 0; ti < tiles.size(); ++ti) {
    const auto& t = tiles[ti];
    const int x0 = static_cast<int>(ti % static_cast<size_t>(cols)) * L.tile_width,
              y0 = static_cast<int>(ti / static_cast<size_t>(cols)) * L.tile_height;
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = Eigen::Vector3d::Constant(-1e300);
    std::vector<Eigen::Vector3d> cam(static_cast<size_t>(t.vertices.rows())), colours(cam.size());
    for (Eigen::Index i = 0; i < t.vertices.rows(); ++i) {
      const auto k = static_cast<size_t>(i);
      cam[k] = project(t.vertices.row(i).transpose());
      lo = lo.cwiseMin(cam[k]), hi = hi.cwiseMax(cam[k]);
      colours[k] = Eigen::Vector3d(t.colours[3 * k], t.colours[3 * k + 1], t.colours[3 * k + 2]);
    }
    // Centred horizontally, feet (lowest point) near the bottom of the tile.
    geometry::PreviewViewport vp;
    vp.x0 = x0, vp.x1 = x0 + L.tile_width, vp.y0 = y0, vp.y1 = y0 + L.tile_height;
    vp.origin_x = x0 + 0.5 * L.tile_width - 0.5 * (lo.x() + hi.x()) * ppm;
    vp.origin_y = y0 + 0.96 * L.tile_height + lo.y() * ppm;
    vp.scale = ppm;
    geometry::draw_preview_mesh(cam, t.triangles, colours, vp, shading, depth, img);
  }
  return img;
}

}  // namespace ctrlavatar
