#pragma once
// A picture of a body: front and side orthographic views of a (posed) mesh, side by side, by a
// small host rasterizer (z-buffer, Lambert shading, parts tinted), written as PNG through
// geometry/io/image_io. For people checking a load or a retarget by eye; not the method's renderer.
#include <cstdint>
#include <filesystem>
#include <vector>

#include "geometry/body/body_model.hpp"
#include "geometry/io/image_io.hpp"

namespace ctrlavatar::geometry {

struct PreviewOptions {
  int width = 800;  // both views together
  int height = 600;
  bool tint_parts = true;  // colour face and hands apart from the body
};

// The preview is an 8-bit RGB image (geometry/io/image_io.hpp writes it as PNG).
using PreviewImage = RgbImage;

// Left half: seen from the front (+Z towards the camera, after converting `up` to Y-up); right
// half: from the body's left side (+X towards the camera). Both share one scale. White background.
PreviewImage render_preview(const Vertices& vertices, const Triangles& triangles, UpAxis up,
                            const std::vector<BodyPart>& part_labels = {},
                            const PreviewOptions& options = {});
// A model's (posed) vertices: through model_to_scene when the source placed the model in a scene
// (glTF: Y-up, facing +Z), else by the model's up axis; part labels from the model.
PreviewImage render_preview(const BodyModel& model, const Vertices& posed_vertices,
                            const PreviewOptions& options = {});
// The one host rasterizer of the previews (the body preview above, synth's contact sheet): a mesh
// given in camera coordinates (x right, y up, z towards the camera; orthographic), placed on the
// image by screen = (origin_x + scale·x, origin_y − scale·y), clipped to a viewport, z-buffered in
// `depth` (larger z is nearer; shared by several draws into one image), two-sided Lambert shading
//   pixel = clamp(colour · (ambient + (1 − ambient)·|n·light|), 0, 255)
// with n the face normal, and the colour per vertex in 0..255 units: interpolated across the face
// (`interpolate_colours`) or the face's mean.
struct PreviewViewport {
  int x0 = 0, x1 = 0, y0 = 0, y1 = 0;  // columns [x0, x1), rows [y0, y1)
  double origin_x = 0, origin_y = 0, scale = 1;
};
struct PreviewShading {
  Eigen::Vector3d light = Eigen::Vector3d(0.3, 0.5, 1.0).normalized();  // camera coordinates
  double ambient = 0.25;
  bool interpolate_colours = false;
};
void draw_preview_mesh(const std::vector<Eigen::Vector3d>& camera_points, const Triangles& triangles,
                       const std::vector<Eigen::Vector3d>& vertex_colours, const PreviewViewport& viewport,
                       const PreviewShading& shading, std::vector<double>& depth, PreviewImage& image);

}  // namespace ctrlavatar::geometry
