// The texture step: field forward → rasterizer (posed positions, colours copied on the device) →
// L1 + SSIM (+ VGG) into one dL/dI buffer (render/image_losses.hpp's accumulate) → rasterizer
// backward → field backward → finiteness check → Adam. Each part is waited for so the timings
// split the step; on PoCL the waits cost well under a millisecond per step.
#include "render/texture_step.hpp"

#include <chrono>
#include <cmath>

namespace ctrlavatar::render {

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point& t) {
  const auto now = Clock::now();
  const double ms = std::chrono::duration<double, std::milli>(now - t).count();
  t = now;
  return ms;
}

nn::AdamOptions texture_adam(float lr) {
  nn::AdamOptions o;
  o.lr = lr;
  o.clip_norm = 0.0f;
  return o;
}

}  // namespace

std::vector<size_t> texture_schedule(size_t frames, double scale) {
  if (frames == 0) throw std::invalid_argument("texture schedule: no training frames");
  if (!(scale >= 0) || !std::isfinite(scale))
    throw std::invalid_argument("texture schedule: scale must be >= 0");
  std::vector<size_t> s;
  if (scale == 0) return s;
  const size_t first = std::max<size_t>(1, size_t(std::llround(200.0 * scale)));
  const size_t epochs = std::max<size_t>(1, size_t(std::llround(500.0 * scale)));
  s.assign(first, 0);
  for (size_t e = 0; e < epochs; ++e)
    for (size_t f = 0; f < frames; ++f) s.push_back(f);
  return s;
}

TextureStep::TextureStep(ocl::Context& ctx, ColourField& field, const std::vector<float>& canonical_positions,
                         const std::vector<float>& canonical_normals, const std::vector<uint32_t>& triangles,
                         TextureStepOptions options)
    : field_(field),
      options_(std::move(options)),
      raster_(ctx, options_.raster_options),
      losses_(ctx),
      adam_(ctx, field.store(), texture_adam(options_.lr)),
      reducer_(ctx) {
  if (options_.background.size() != 3)
    throw std::invalid_argument("texture step: background has " + std::to_string(options_.background.size()) +
                                " values, needs 3 (RGB)");
  field_.set_points(ctx, canonical_positions, canonical_normals);
  vertices_ = field_.vertex_count();
  RasterMesh mesh;
  mesh.positions = canonical_positions;
  mesh.triangles = triangles;
  triangles_ = triangles;
  mesh.channels = 3;
  mesh.attributes.assign(canonical_positions.size(), 0.5f);  // replaced by the field's colours each step
  raster_.set_mesh(mesh);
  vgg_ = make_perceptual_loss(ctx, options_.vgg_weights, perceptual_message_);
}

void TextureStep::upload_frame(ocl::Context& ctx, const TextureFrame& frame) {
  auto t = Clock::now();
  const std::string where = "texture frame '" + frame.name + "'";
  if (frame.positions.size() != 3 * vertices_)
    throw std::invalid_argument(where + ": positions: " + std::to_string(frame.positions.size()) +
                                " values, the canonical mesh has " + std::to_string(vertices_) +
                                " vertices x 3");
  if (frame.cameras.empty()) throw std::invalid_argument(where + ": cameras: none");
  const ImageShape shape{frame.cameras.size(), size_t(frame.cameras[0].height),
                         size_t(frame.cameras[0].width), 3};
  if (frame.images.size() != shape.elements())
    throw std::invalid_argument(where + ": images: " + std::to_string(frame.images.size()) + " values, " +
                                std::to_string(shape.count) + " views of " + std::to_string(shape.width) +
                                "x" + std::to_string(shape.height) + "x3 need " +
                                std::to_string(shape.elements()));
  raster_.set_positions(frame.positions);  // validates finiteness
  const bool cached = !frame.name.empty() && frame.name == target_name_ &&
                      shape.elements() == shape_.elements() && shape.count == shape_.count &&
                      shape.width == shape_.width;
  if (!cached) {
    for (size_t i = 0; i < frame.images.size(); ++i)
      if (!std::isfinite(frame.images[i]))
        throw std::invalid_argument(where + ": images: value " + std::to_string(i) + " is not finite");
    target_name_.clear();
    shape_ = shape;
    if (target_.size() != shape.elements())
      target_ = ocl::Buffer<float>(ctx, shape.elements(), "texture target");
    target_.upload(ctx.queue(), frame.images);
    if (vgg_) vgg_->set_target(target_, shape_);
    target_name_ = frame.name;
  }
  ctx.queue().finish();
  upload_ms_ = ms_since(t);
}

TextureTerms TextureStep::loss(ocl::Context& ctx, const TextureFrame& frame, bool with_gradient) {
  TextureTerms out;
  upload_frame(ctx, frame);
  out.ms.upload = upload_ms_;
  auto& q = ctx.queue();
  auto t = Clock::now();
  if (with_gradient) field_.store().zero_grad(q);
  // Only the visible rows for this loss; every row again afterwards (also when it throws), so a
  // caller's field.forward() colours the whole mesh.
  struct AllRowsAfter {
    ocl::Context& ctx;
    ColourField& field;
    ~AllRowsAfter() { field.set_rows(ctx, {}); }
  } all_rows_after{ctx, field_};
  field_.set_rows(ctx, visible_rows(ctx, frame));
  last_rows_ = field_.row_count();
  const ocl::Buffer<float>& colours = field_.forward(ctx);
  q.finish();
  out.ms.field_forward = ms_since(t);

  raster_.set_attributes(colours);
  raster_.render_on_device(frame.cameras, options_.background);
  q.finish();
  out.ms.raster = ms_since(t);

  const auto& w = options_.weights;
  ocl::Buffer<float>* grad = nullptr;
  if (with_gradient) {
    if (grad_image_.size() != shape_.elements())
      grad_image_ = ocl::Buffer<float>(ctx, shape_.elements(), "texture dL/dI");
    grad = &grad_image_;
  }
  const auto& image = raster_.image_buffer();
  out.l1 = losses_.l1(image, target_, shape_, grad, float(w.l1), false);
  out.ssim = losses_.ssim(image, target_, shape_, grad, float(-w.ssim), true);
  if (vgg_ && w.perceptual != 0)
    out.perceptual = vgg_->loss_to_target(image, shape_, grad, float(w.perceptual), true);
  out.total = w.l1 * out.l1 + w.ssim * (1.0 - out.ssim) + (vgg_ ? w.perceptual * out.perceptual : 0.0);
  q.finish();
  out.ms.loss = ms_since(t);
  const std::pair<const char*, double> terms[] = {
      {"L1", out.l1}, {"SSIM", out.ssim}, {"perceptual", out.perceptual}};
  for (const auto& [name, value] : terms)
    if (!std::isfinite(value))
      throw NonFiniteTextureLoss("texture step " + std::to_string(adam_.steps() + 1) + " on frame '" +
                                 frame.name + "': the " + name + " term is " + std::to_string(value) +
                                 "; parameters left at the last step");
  if (!with_gradient) return out;

  raster_.backward_on_device(grad_image_);
  q.finish();
  out.ms.raster_backward = ms_since(t);
  field_.backward(ctx, raster_.grad_attributes_buffer());
  q.finish();
  out.ms.field_backward = ms_since(t);
  return out;
}

TextureTerms TextureStep::step(ocl::Context& ctx, const TextureFrame& frame) {
  TextureTerms out = loss(ctx, frame, true);
  auto t = Clock::now();
  // A NaN colour gradient can leave the loss finite (a NaN parameter behind a saturated sigmoid):
  // one deterministic reduction of the gradient, read back, the first bad tensor named.
  auto& store = field_.store();
  const float sumsq = reducer_.reduce(store.grads(), ocl::ReduceOp::SumOfSquares, store.size());
  if (!std::isfinite(sumsq)) {
    const auto g = store.download_grads(ctx.queue());
    std::string where = "?";
    for (const auto& v : store.views()) {
      bool bad = false;
      for (size_t k = v.offset; k < v.offset + v.count && !bad; ++k) bad = !std::isfinite(g[k]);
      if (bad) {
        where = v.name;
        break;
      }
    }
    throw NonFiniteTextureLoss("texture step " + std::to_string(adam_.steps() + 1) + " on frame '" +
                               frame.name + "': the gradient is not finite (first in " + where +
                               "); parameters left at the last step");
  }
  adam_.step(ctx);
  ctx.queue().finish();
  out.ms.adam = ms_since(t);
  return out;
}

const std::vector<uint32_t>& TextureStep::visible_rows(ocl::Context& ctx, const TextureFrame& frame) {
  if (!frame.name.empty()) {
    const auto found = visible_.find(frame.name);
    if (found != visible_.end()) return found->second;
  }
  // The ids do not depend on the colours: one pass with whatever attributes the rasterizer holds.
  raster_.render_on_device(frame.cameras, options_.background);
  std::vector<int32_t> ids(shape_.count * shape_.height * shape_.width);
  raster_.ids_buffer().download(ctx.queue(), ids.data(), ids.size());
  std::vector<std::uint8_t> seen(vertices_, 0);
  for (const int32_t t : ids)
    if (t >= 0)
      for (int k = 0; k < 3; ++k) seen[triangles_[3 * size_t(t) + size_t(k)]] = 1;
  std::vector<uint32_t> rows;
  for (size_t v = 0; v < vertices_; ++v)
    if (seen[v]) rows.push_back(uint32_t(v));
  if (rows.empty()) rows.push_back(0);  // nothing in view: one row keeps the field's passes well-formed
  if (frame.name.empty()) return scratch_rows_ = std::move(rows);
  return visible_[frame.name] = std::move(rows);
}

std::vector<float> TextureStep::last_images(ocl::Context& ctx) {
  std::vector<float> out(shape_.elements());
  raster_.image_buffer().download(ctx.queue(), out.data(), out.size());
  return out;
}

std::vector<int32_t> TextureStep::last_ids(ocl::Context& ctx) {
  std::vector<int32_t> out(shape_.count * shape_.height * shape_.width);
  raster_.ids_buffer().download(ctx.queue(), out.data(), out.size());
  return out;
}

}  // namespace ctrlavatar::render
