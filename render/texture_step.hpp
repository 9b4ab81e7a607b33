#pragma once
// One optimisation step of the texture stage (CtrlAvatar eq. 10; REFERENCE.md "Texture stage"):
//   c      = f_colour(PE₁₀([V_o, N_o]))                 the canonical mesh's colours (pose-free)
//   I_φ    = G(V_d, F, c; φ)                             the POSED mesh rasterized from each view φ
//   L      = 100·mean|I − I_gt| + 50·(1 − SSIM(I, I_gt)) + 5·Σ_l mean|Ψ_l(I) − Ψ_l(I_gt)|
// (L1 and SSIM means over every pixel and channel of the views: the paper's ¼Σ_φ over 4 views;
// unlit albedo on a white background in both, so the loss only moves where either image has the
// subject; the VGG16 term only when a weights file is given, else said once in the message),
// then dL/dI → the rasterizer's backward → dL/dc per vertex → the field's backward → Adam
// (lr 5e−3, no clipping). The posed positions V_d are an input (IDN⁻¹ + LBS of the frozen
// geometry networks, or plain LBS in tests): nothing here reaches the geometry.
// Only the vertices of triangles some view sees are evaluated (found by one id pass per frame,
// cached by name): the same loss and gradient, for ~⅓ of the field's cost at 128² views.
// A loss or gradient that is not finite stops the step before Adam (the parameters stay) with
// NonFiniteTextureLoss naming the term or the first parameter tensor at fault.
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/ocl/context.hpp"
#include "host/ocl/reduce.hpp"
#include "nn/optimizer.hpp"
#include "render/camera.hpp"
#include "render/color_field.hpp"
#include "render/image_losses.hpp"
#include "render/rasterizer.hpp"
#include "render/vgg.hpp"

namespace ctrlavatar::render {

struct TextureLossWeights {
  double l1 = 100.0, ssim = 50.0, perceptual = 5.0;
};

struct TextureStepOptions {
  TextureLossWeights weights;
  float lr = 5e-3f;                                 // Adam (β 0.9, 0.999, ε 1e−8), no clipping
  std::filesystem::path vgg_weights;                // empty: no perceptual term
  std::vector<float> background{1.0f, 1.0f, 1.0f};  // white, as the ground-truth renders
  std::string raster_options;                       // test-only kernel defines for the rasterizer
};

// One training frame: the canonical mesh posed to it, its views and the ground-truth renders.
struct TextureFrame {
  std::vector<float> positions;  // V×3, the posed canonical mesh (same vertices and triangles)
  std::vector<Camera> cameras;   // N views of one size
  std::vector<float> images;     // N×H×W×3 in [0, 1], the rasterizer's layout
  // Identifies the images for the step's caches (their device copy, the VGG target features):
  // frames with the same non-empty name must have the same images and cameras; empty: no cache.
  std::string name;
};

// Milliseconds per part of the last step (each part waited for: host wall clock, so the parts
// add up to the step).
struct TextureTimings {
  double upload = 0;           // the frame's positions and (when not cached) images
  double field_forward = 0;    // colours of every vertex
  double raster = 0;           // the posed mesh in every view
  double loss = 0;             // L1 + SSIM (+ VGG) values and dL/dI
  double raster_backward = 0;  // dL/dI → dL/dc
  double field_backward = 0;   // dL/dc → dL/dθ
  double adam = 0;             // the finiteness check and the update
  double total() const {
    return upload + field_forward + raster + loss + raster_backward + field_backward + adam;
  }
};

struct TextureTerms {
  double l1 = 0, ssim = 0;
  double perceptual = 0;  // 0 when the term is off
  double total = 0;       // the weighted sum
  TextureTimings ms;
};

class NonFiniteTextureLoss : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The reference's schedule scaled by a preset factor: round(200·scale) steps on frame 0, then
// round(500·scale) epochs over frames 0..frames−1 in order (at least one step each when scale > 0).
// Returns the frame index of every step.
std::vector<size_t> texture_schedule(size_t frames, double scale);

class TextureStep {
 public:
  // The canonical mesh (V×3 positions and unit normals, T×3 triangles) the field colours.
  TextureStep(ocl::Context& ctx, ColourField& field, const std::vector<float>& canonical_positions,
              const std::vector<float>& canonical_normals, const std::vector<uint32_t>& triangles,
              TextureStepOptions options = {});

  // One step on one frame; the terms are those before the update.
  TextureTerms step(ocl::Context& ctx, const TextureFrame& frame);
  // The loss without the update; with_gradient: also dL/dθ in the field's store (zeroed first).
  TextureTerms loss(ocl::Context& ctx, const TextureFrame& frame, bool with_gradient);

  // The renders of the last step or loss (N×H×W×3) and which pixels the mesh covers (ids ≥ 0).
  std::vector<float> last_images(ocl::Context& ctx);
  std::vector<int32_t> last_ids(ocl::Context& ctx);

  // Whether the perceptual term is on, and the sentence that says so (log it once).
  bool perceptual_on() const { return vgg_ != nullptr; }
  const std::string& perceptual_message() const { return perceptual_message_; }
  // How many vertices the last step or loss evaluated (those its views see); the field is back
  // to every vertex afterwards.
  size_t last_rows() const { return last_rows_; }
  nn::Adam& adam() { return adam_; }
  ColourField& field() { return field_; }
  Rasterizer& rasterizer() { return raster_; }
  ImageLosses& losses() { return losses_; }

 private:
  void upload_frame(ocl::Context& ctx, const TextureFrame& frame);
  // The vertices of the triangles the frame's views see (its positions uploaded): the only rows
  // of the field a step evaluates, exact because the rasterizer reads no other vertex (no
  // antialiasing) and sends them no gradient. Cached by frame name (empty name: not cached).
  const std::vector<uint32_t>& visible_rows(ocl::Context& ctx, const TextureFrame& frame);

  ColourField& field_;
  TextureStepOptions options_;
  size_t vertices_ = 0;
  Rasterizer raster_;
  ImageLosses losses_;
  std::unique_ptr<VggPerceptual> vgg_;
  std::string perceptual_message_;
  nn::Adam adam_;
  ocl::Reducer reducer_;
  ocl::Buffer<float> target_, grad_image_;
  std::string target_name_;
  std::vector<uint32_t> triangles_;
  std::map<std::string, std::vector<uint32_t>> visible_;
  std::vector<uint32_t> scratch_rows_;
  size_t last_rows_ = 0;
  ImageShape shape_;
  double upload_ms_ = 0;
};

}  // namespace ctrlavatar::render
