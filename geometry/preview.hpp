#pragma once
// A picture of a body: front and side orthographic views of a (posed) mesh, side by side, by a
// small host rasterizer (z-buffer, Lambert shading, parts tinted), written as PNG through
// OpenImageIO. For people checking a load or a retarget by eye; not the method's renderer.
#include <cstdint>
#include <filesystem>
#include <vector>

#include "geometry/body_model.hpp"

namespace ctrlavatar::geometry {

struct PreviewOptions {
  int width = 800;   // both views together
  int height = 600;
  bool tint_parts = true;  // colour face and hands apart from the body
};

struct PreviewImage {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // row-major, top row first
  uint8_t at(int x, int y, int c) const { return rgb[(static_cast<size_t>(y) * static_cast<size_t>(width) + static_cast<size_t>(x)) * 3 + static_cast<size_t>(c)]; }
};

// Left half: seen from the front (+Z towards the camera, after converting `up` to Y-up); right
// half: from the body's left side (+X towards the camera). Both share one scale. White background.
PreviewImage render_preview(const Vertices& vertices, const Triangles& triangles, UpAxis up,
                            const std::vector<BodyPart>& part_labels = {}, const PreviewOptions& options = {});
// A model's (posed) vertices: through model_to_scene when the source placed the model in a scene
// (glTF: Y-up, facing +Z), else by the model's up axis; part labels from the model.
PreviewImage render_preview(const BodyModel& model, const Vertices& posed_vertices, const PreviewOptions& options = {});
// Throws std::runtime_error naming the file if OpenImageIO cannot write it.
void write_png(const PreviewImage& image, const std::filesystem::path& path);

}  // namespace ctrlavatar::geometry
