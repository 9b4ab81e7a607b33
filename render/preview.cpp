#include "render/preview.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "geometry/body/rotation.hpp"
#include "host/base/errors.hpp"

namespace ctrlavatar::geometry {

namespace {

Eigen::Vector3d part_colour(BodyPart p, bool tint) {
  if (!tint) return {0.80, 0.72, 0.64};
  switch (p) {
    case BodyPart::Face:
      return {0.92, 0.78, 0.66};
    case BodyPart::LeftHand:
      return {0.55, 0.70, 0.90};
    case BodyPart::RightHand:
      return {0.90, 0.60, 0.55};
    case BodyPart::Body:
      break;
  }
  return {0.80, 0.72, 0.64};
}

// Z-buffered fill of one screen-space triangle (x right, y down, in pixels; larger z is nearer)
// clipped to the viewport: `shade_pixel(index, w0, w1, w2)` colours pixel `index` (row-major) from
// the barycentric weights of a, b, c wherever the triangle is nearer than `depth`.
template <class ShadePixel>
void fill_triangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                   const PreviewViewport& vp, int image_width, std::vector<double>& depth,
                   ShadePixel&& shade_pixel) {
  const double area = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
  if (std::abs(area) < 1e-12) return;
  const int xmin = std::max(vp.x0, static_cast<int>(std::floor(std::min({a.x(), b.x(), c.x()}))));
  const int xmax = std::min(vp.x1 - 1, static_cast<int>(std::ceil(std::max({a.x(), b.x(), c.x()}))));
  const int ymin = std::max(vp.y0, static_cast<int>(std::floor(std::min({a.y(), b.y(), c.y()}))));
  const int ymax = std::min(vp.y1 - 1, static_cast<int>(std::ceil(std::max({a.y(), b.y(), c.y()}))));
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

}  // namespace

void draw_preview_mesh(const std::vector<Eigen::Vector3d>& cam, const Triangles& t,
                       const std::vector<Eigen::Vector3d>& colours, const PreviewViewport& vp,
                       const PreviewShading& shading, std::vector<double>& depth, PreviewImage& img) {
  if (colours.size() != cam.size()) throw ArgumentError("draw_preview_mesh: one colour per vertex needed");
  if (depth.size() != static_cast<size_t>(img.width) * static_cast<size_t>(img.height))
    throw ArgumentError("draw_preview_mesh: the depth buffer does not match the image");
  std::vector<Eigen::Vector3d> px(cam.size());
  for (size_t i = 0; i < cam.size(); ++i)
    px[i] =
        Eigen::Vector3d(vp.origin_x + cam[i].x() * vp.scale, vp.origin_y - cam[i].y() * vp.scale, cam[i].z());
  for (Eigen::Index f = 0; f < t.rows(); ++f) {
    const auto i0 = static_cast<size_t>(t(f, 0)), i1 = static_cast<size_t>(t(f, 1)),
               i2 = static_cast<size_t>(t(f, 2));
    Eigen::Vector3d n = (cam[i1] - cam[i0]).cross(cam[i2] - cam[i0]);
    if (n.norm() == 0) continue;
    n.normalize();
    const double shade =
        shading.ambient +
        (1.0 - shading.ambient) * std::abs(n.dot(shading.light));  // two-sided: open meshes still read
    const Eigen::Vector3d face = (colours[i0] + colours[i1] + colours[i2]) / 3.0;
    fill_triangle(px[i0], px[i1], px[i2], vp, img.width, depth,
                  [&](size_t idx, double w0, double w1, double w2) {
                    const Eigen::Vector3d c =
                        shading.interpolate_colours
                            ? Eigen::Vector3d(w0 * colours[i0] + w1 * colours[i1] + w2 * colours[i2])
                            : face;
                    for (int ch = 0; ch < 3; ++ch)
                      img.rgb[idx * 3 + static_cast<size_t>(ch)] =
                          static_cast<uint8_t>(std::clamp(shade * c[ch], 0.0, 255.0));
                  });
  }
}

namespace {

// One view into the [x0, x0 + w) columns. `view` maps Y-up model coordinates to camera
// coordinates: x right, y up, z towards the camera.
void draw_view(const Vertices& v, const Triangles& t, const std::vector<BodyPart>& labels,
               const Eigen::Matrix3d& view, const Eigen::Vector3d& centre, double pixels_per_metre, int x0,
               int w, int h, bool tint, std::vector<double>& depth, PreviewImage& img) {
  std::vector<Eigen::Vector3d> cam(static_cast<size_t>(v.rows())), colours(cam.size());
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    cam[static_cast<size_t>(i)] = view * (v.row(i).transpose() - centre);
    colours[static_cast<size_t>(i)] =
        255.0 * part_colour(labels.empty() ? BodyPart::Body : labels[static_cast<size_t>(i)], tint);
  }
  PreviewViewport vp;
  vp.x0 = x0, vp.x1 = x0 + w, vp.y0 = 0, vp.y1 = h;
  vp.origin_x = x0 + 0.5 * w, vp.origin_y = 0.5 * h, vp.scale = pixels_per_metre;
  draw_preview_mesh(cam, t, colours, vp, PreviewShading{}, depth, img);
}

}  // namespace

PreviewImage render_preview(const Vertices& vertices, const Triangles& triangles, UpAxis up,
                            const std::vector<BodyPart>& part_labels, const PreviewOptions& options) {
  if (options.width < 2 || options.height < 1)
    throw ArgumentError("render_preview: the image needs at least 2×1 pixels");
  if (!part_labels.empty() && part_labels.size() != static_cast<size_t>(vertices.rows()))
    throw ArgumentError("render_preview: one part label per vertex needed");
  PreviewImage img;
  img.width = options.width;
  img.height = options.height;
  img.rgb.assign(static_cast<size_t>(img.width) * static_cast<size_t>(img.height) * 3, 255);
  if (vertices.rows() == 0) return img;
  // Everything in Y-up; one scale for both views so their heights agree.
  const Eigen::Matrix3d to_y = up_axis_change(up, UpAxis::Y);
  Vertices v = vertices * to_y.transpose();
  const Eigen::Vector3d lo = v.colwise().minCoeff(), hi = v.colwise().maxCoeff();
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const Eigen::Vector3d extent = (hi - lo).cwiseMax(1e-9);
  const int half = img.width / 2;
  const double fit = 0.9 * std::min({half / std::max(extent.x(), extent.z()), img.height / extent.y()});
  std::vector<double> depth(static_cast<size_t>(img.width) * static_cast<size_t>(img.height),
                            -std::numeric_limits<double>::infinity());
  const Eigen::Matrix3d front = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d side;  // camera on +X looking at the body's left side: camera x = −model z
  side << 0, 0, -1, 0, 1, 0, 1, 0, 0;
  draw_view(v, triangles, part_labels, front, centre, fit, 0, half, img.height, options.tint_parts, depth,
            img);
  draw_view(v, triangles, part_labels, side, centre, fit, half, img.width - half, img.height,
            options.tint_parts, depth, img);
  return img;
}

PreviewImage render_preview(const BodyModel& model, const Vertices& posed_vertices,
                            const PreviewOptions& options) {
  if (model.model_to_scene.isIdentity())
    return render_preview(posed_vertices, model.triangles, model.up, model.part_labels, options);
  const Eigen::Matrix3d r = model.model_to_scene.topLeftCorner<3, 3>();
  const Vertices scene = posed_vertices * r.transpose();  // translation does not change the picture
  return render_preview(scene, model.triangles, UpAxis::Y, model.part_labels, options);
}

}  // namespace ctrlavatar::geometry
