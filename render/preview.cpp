#include "render/preview.hpp"


#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "geometry/body/rotation.hpp"

namespace ctrlavatar::geometry {

namespace {

Eigen::Vector3d part_colour(BodyPart p, bool tint) {
  if (!tint) return {0.80, 0.72, 0.64};
  switch (p) {
    case BodyPart::Face: return {0.92, 0.78, 0.66};
    case BodyPart::LeftHand: return {0.55, 0.70, 0.90};
    case BodyPart::RightHand: return {0.90, 0.60, 0.55};
    case BodyPart::Body: break;
  }
  return {0.80, 0.72, 0.64};
}

// Rasterizes one view into the [x0, x0 + w) columns. `view` maps Y-up model coordinates to
// camera coordinates: x right, y up, z towards the camera.
void draw_view(const Vertices& v, const Triangles& t, const std::vector<BodyPart>& labels, const Eigen::Matrix3d& view,
               const Eigen::Vector3d& centre, double pixels_per_metre, int x0, int w, int h, bool tint, std::vector<double>& depth,
               PreviewImage& img) {
  std::vector<Eigen::Vector3d> p(static_cast<size_t>(v.rows()));
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    const Eigen::Vector3d c = view * (v.row(i).transpose() - centre);
    p[static_cast<size_t>(i)] = Eigen::Vector3d(x0 + 0.5 * w + c.x() * pixels_per_metre, 0.5 * h - c.y() * pixels_per_metre, c.z());
  }
  const Eigen::Vector3d light = Eigen::Vector3d(0.3, 0.5, 1.0).normalized();
  for (Eigen::Index f = 0; f < t.rows(); ++f) {
    const Eigen::Vector3d& a = p[static_cast<size_t>(t(f, 0))];
    const Eigen::Vector3d& b = p[static_cast<size_t>(t(f, 1))];
    const Eigen::Vector3d& c = p[static_cast<size_t>(t(f, 2))];
    // Normal in camera space (screen y points down, so flip it back).
    const Eigen::Vector3d ca = view * (v.row(t(f, 0)).transpose()), cb = view * (v.row(t(f, 1)).transpose()), cc = view * (v.row(t(f, 2)).transpose());
    Eigen::Vector3d n = (cb - ca).cross(cc - ca);
    if (n.norm() == 0) continue;
    n.normalize();
    const double shade = 0.25 + 0.75 * std::abs(n.dot(light));  // two-sided: open meshes still read
    Eigen::Vector3d colour = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k)
      colour += part_colour(labels.empty() ? BodyPart::Body : labels[static_cast<size_t>(t(f, k))], tint) / 3.0;
    fill_triangle(a, b, c, x0, x0 + w, 0, h, img.width, depth, [&](size_t idx, double, double, double) {
      for (int ch = 0; ch < 3; ++ch) img.rgb[idx * 3 + static_cast<size_t>(ch)] = static_cast<uint8_t>(std::clamp(255.0 * shade * colour[ch], 0.0, 255.0));
    });
  }
}

}  // namespace

PreviewImage render_preview(const Vertices& vertices, const Triangles& triangles, UpAxis up, const std::vector<BodyPart>& part_labels,
                            const PreviewOptions& options) {
  if (options.width < 2 || options.height < 1) throw std::invalid_argument("render_preview: the image needs at least 2×1 pixels");
  if (!part_labels.empty() && part_labels.size() != static_cast<size_t>(vertices.rows()))
    throw std::invalid_argument("render_preview: one part label per vertex needed");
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
  std::vector<double> depth(static_cast<size_t>(img.width) * static_cast<size_t>(img.height), -std::numeric_limits<double>::infinity());
  const Eigen::Matrix3d front = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d side;  // camera on +X looking at the body's left side: camera x = −model z
  side << 0, 0, -1, 0, 1, 0, 1, 0, 0;
  draw_view(v, triangles, part_labels, front, centre, fit, 0, half, img.height, options.tint_parts, depth, img);
  draw_view(v, triangles, part_labels, side, centre, fit, half, img.width - half, img.height, options.tint_parts, depth, img);
  return img;
}

PreviewImage render_preview(const BodyModel& model, const Vertices& posed_vertices, const PreviewOptions& options) {
  if (model.model_to_scene.isIdentity()) return render_preview(posed_vertices, model.triangles, model.up, model.part_labels, options);
  const Eigen::Matrix3d r = model.model_to_scene.topLeftCorner<3, 3>();
  const Vertices scene = posed_vertices * r.transpose();  // translation does not change the picture
  return render_preview(scene, model.triangles, UpAxis::Y, model.part_labels, options);
}

}  // namespace ctrlavatar::geometry
