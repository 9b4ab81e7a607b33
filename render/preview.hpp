#pragma once
// A picture of a body: front and side orthographic views of a (posed) mesh, side by side, by a
// small host rasterizer (z-buffer, Lambert shading, parts tinted), written as PNG through
// geometry/io/image_io. For people checking a load or a retarget by eye; not the method's renderer.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <vector>

#include "geometry/body/body_model.hpp"
#include "geometry/io/image_io.hpp"

namespace ctrlavatar::geometry {

struct PreviewOptions {
  int width = 800;   // both views together
  int height = 600;
  bool tint_parts = true;  // colour face and hands apart from the body
};

// The preview is an 8-bit RGB image (geometry/io/image_io.hpp writes it as PNG).
using PreviewImage = RgbImage;

// Left half: seen from the front (+Z towards the camera, after converting `up` to Y-up); right
// half: from the body's left side (+X towards the camera). Both share one scale. White background.
PreviewImage render_preview(const Vertices& vertices, const Triangles& triangles, UpAxis up,
                            const std::vector<BodyPart>& part_labels = {}, const PreviewOptions& options = {});
// A model's (posed) vertices: through model_to_scene when the source placed the model in a scene
// (glTF: Y-up, facing +Z), else by the model's up axis; part labels from the model.
PreviewImage render_preview(const BodyModel& model, const Vertices& posed_vertices, const PreviewOptions& options = {});
// Z-buffered fill of one screen-space triangle (x right, y down, in pixels; larger z is nearer),
// clipped to columns [x0, x1) and rows [y0, y1) of an image `image_width` pixels wide:
// `shade_pixel(index, w0, w1, w2)` colours pixel `index` (row-major) from the barycentric weights
// of a, b, c wherever the triangle is nearer than `depth`. Shared by the preview and synth's
// contact sheet (flat part tints there, interpolated vertex colours here).
template <class ShadePixel>
void fill_triangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c, int x0, int x1, int y0, int y1,
                   int image_width, std::vector<double>& depth, ShadePixel&& shade_pixel) {
  const double area = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
  if (std::abs(area) < 1e-12) return;
  const int xmin = std::max(x0, static_cast<int>(std::floor(std::min({a.x(), b.x(), c.x()}))));
  const int xmax = std::min(x1 - 1, static_cast<int>(std::ceil(std::max({a.x(), b.x(), c.x()}))));
  const int ymin = std::max(y0, static_cast<int>(std::floor(std::min({a.y(), b.y(), c.y()}))));
  const int ymax = std::min(y1 - 1, static_cast<int>(std::ceil(std::max({a.y(), b.y(), c.y()}))));
  for (int y = ymin; y <= ymax; ++y)
    for (int x = xmin; x <= xmax; ++x) {
      const double px = x + 0.5, py = y + 0.5;
      const double w0 = ((b.x() - px) * (c.y() - py) - (b.y() - py) * (c.x() - px)) / area;
      const double w1 = ((c.x() - px) * (a.y() - py) - (c.y() - py) * (a.x() - px)) / area;
      const double w2 = 1.0 - w0 - w1;
      if (w0 < 0 || w1 < 0 || w2 < 0) continue;
      const double z = w0 * a.z() + w1 * b.z() + w2 * c.z();
      const size_t idx = static_cast<size_t>(y) * static_cast<size_t>(image_width) + static_cast<size_t>(x);
      if (z <= depth[idx]) continue;
      depth[idx] = z;
      shade_pixel(idx, w0, w1, w2);
    }
}


}  // namespace ctrlavatar::geometry
