#include "render/contact_sheet.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace ctrlavatar {

geometry::PreviewImage contact_sheet(const std::vector<SheetTile>& tiles, const SheetLayout& L) {
  const int cols = std::max(1, std::min(L.columns, static_cast<int>(tiles.size())));
  const int rows = static_cast<int>((tiles.size() + static_cast<size_t>(cols) - 1) / static_cast<size_t>(cols));
  geometry::PreviewImage img;
  img.width = cols * L.tile_width;
  img.height = std::max(1, rows) * L.tile_height;
  img.rgb.assign(static_cast<size_t>(img.width) * static_cast<size_t>(img.height) * 3, 255);
  if (tiles.empty()) return img;
  // Camera axes: screen x = the body's left (as the preview: the viewer faces the body), y = up,
  // depth = front (towards the camera).
  auto project = [&](const Eigen::Vector3d& p) { return Eigen::Vector3d(p.dot(L.left), p.dot(L.up), p.dot(L.front)); };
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
  const Eigen::Vector3d light = Eigen::Vector3d(0.3, 0.6, 1.0).normalized();
  std::vector<double> depth(static_cast<size_t>(img.width) * static_cast<size_t>(img.height), -std::numeric_limits<double>::infinity());
  for (size_t ti = 0; ti < tiles.size(); ++ti) {
    const auto& t = tiles[ti];
    const int x0 = static_cast<int>(ti % static_cast<size_t>(cols)) * L.tile_width, y0 = static_cast<int>(ti / static_cast<size_t>(cols)) * L.tile_height;
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = Eigen::Vector3d::Constant(-1e300);
    std::vector<Eigen::Vector3d> cam(static_cast<size_t>(t.vertices.rows()));
    for (Eigen::Index i = 0; i < t.vertices.rows(); ++i) {
      cam[static_cast<size_t>(i)] = project(t.vertices.row(i).transpose());
      lo = lo.cwiseMin(cam[static_cast<size_t>(i)]), hi = hi.cwiseMax(cam[static_cast<size_t>(i)]);
    }
    // Centred horizontally, feet (lowest point) near the bottom of the tile.
    const double cx = 0.5 * (lo.x() + hi.x());
    std::vector<Eigen::Vector3d> px(cam.size());
    for (size_t i = 0; i < cam.size(); ++i)
      px[i] = Eigen::Vector3d(x0 + 0.5 * L.tile_width + (cam[i].x() - cx) * ppm, y0 + 0.96 * L.tile_height - (cam[i].y() - lo.y()) * ppm, cam[i].z());
    for (Eigen::Index f = 0; f < t.triangles.rows(); ++f) {
      const auto i0 = static_cast<size_t>(t.triangles(f, 0)), i1 = static_cast<size_t>(t.triangles(f, 1)), i2 = static_cast<size_t>(t.triangles(f, 2));
      const Eigen::Vector3d& a = px[i0];
      const Eigen::Vector3d& b = px[i1];
      const Eigen::Vector3d& c = px[i2];
      Eigen::Vector3d n = (cam[i1] - cam[i0]).cross(cam[i2] - cam[i0]);
      if (n.norm() == 0) continue;
      n.normalize();
      const double shade = 0.3 + 0.7 * std::abs(n.dot(light));
      geometry::fill_triangle(a, b, c, x0, x0 + L.tile_width, y0, y0 + L.tile_height, img.width, depth,
                              [&](size_t idx, double w0, double w1, double w2) {
                                for (int ch = 0; ch < 3; ++ch) {
                                  const auto k = static_cast<size_t>(ch);
                                  const double col = w0 * t.colours[3 * i0 + k] + w1 * t.colours[3 * i1 + k] + w2 * t.colours[3 * i2 + k];
                                  img.rgb[idx * 3 + k] = static_cast<uint8_t>(std::clamp(shade * col, 0.0, 255.0));
                                }
                              });
    }
  }
  return img;
}

}  // namespace ctrlavatar
