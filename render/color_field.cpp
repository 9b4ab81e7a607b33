// The colour field: nn::Mlp on the packed [x_c, n_c] of each vertex chunk (kernels/render_colour.cl),
// the chunk's colours copied into one V×3 buffer; backward slices dL/dcolours per chunk and
// re-runs the forward of every chunk whose activations the MLP no longer holds.
#include "render/color_field.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "nn/checkpoint.hpp"
#include "nn/kernels.hpp"

namespace ctrlavatar::render {

void ColourField::validate(const nn::MlpConfig& c, const std::string& where) {
  auto fail = [&](const std::string& what) {
    throw std::invalid_argument(where + ": colour field: " + what);
  };
  if (c.input != 6) fail("input is " + std::to_string(c.input) + " values, needs 6 (position, normal)");
  if (c.output != 3) fail("output is " + std::to_string(c.output) + " values, needs 3 (RGB)");
  if (c.output_activation != nn::ActivationKind::Sigmoid)
    fail("output activation is " + nn::activation_name(c.output_activation) +
         ", needs sigmoid (colours in (0, 1))");
  if (!c.skip.empty() && c.hidden <= c.encoded_input())
    fail("a skip layer needs hidden width " + std::to_string(c.hidden) + " above the encoded input " +
         std::to_string(c.encoded_input()));
}

nn::MlpConfig ColourField::load_config(const std::filesystem::path& file) {
  nn::MlpConfig c;
  try {
    c = nn::MlpConfig::load(file);
  } catch (const std::exception& e) {
    throw std::invalid_argument(file.string() + ": " + e.what());
  }
  validate(c, file.string());
  return c;
}

ColourField::ColourField(ocl::Context& ctx, nn::MlpConfig config, const std::string& build_options)
    : config_(std::move(config)),
      pack_(ctx.program("render_colour.cl", build_options), "colour_pack"),
      scatter_(ctx.program("render_colour.cl", build_options), "colour_scatter"),
      slice_(ctx.program("render_colour.cl", build_options), "colour_slice") {
  validate(config_, "colour config");
  mlp_ = std::make_unique<nn::Mlp>(ctx, store_, config_, "colour.");
  mlp_->set_input_gradient(false);  // positions and normals are data
  store_.allocate(ctx);
}

void ColourField::initialize(ocl::Context& ctx, std::uint64_t seed) { mlp_->initialize(ctx, seed); }

void ColourField::set_points(ocl::Context& ctx, const std::vector<float>& positions,
                             const std::vector<float>& normals) {
  if (positions.size() % 3 || positions.empty())
    throw std::invalid_argument("colour field: positions: " + std::to_string(positions.size()) +
                                " values, expected a positive multiple of 3");
  if (normals.size() != positions.size())
    throw std::invalid_argument("colour field: normals: " + std::to_string(normals.size()) +
                                " values, positions have " + std::to_string(positions.size()));
  for (size_t i = 0; i < positions.size(); ++i)
    if (!std::isfinite(positions[i]) || !std::isfinite(normals[i]))
      throw std::invalid_argument(std::string("colour field: ") +
                                  (std::isfinite(positions[i]) ? "normals" : "positions") + ": vertex " +
                                  std::to_string(i / 3) + " is not finite");
  vertices_ = positions.size() / 3;
  positions_ = ocl::Buffer<float>(ctx, positions, "colour positions");
  normals_ = ocl::Buffer<float>(ctx, normals, "colour normals");
  colours_ = ocl::Buffer<float>(ctx, positions.size(), "colour output");
  colours_.fill(ctx.queue(), 0.0f);  // rows a forward does not reach stay finite
  all_rows_ = false;                 // a new vertex count: the identity list is rebuilt
  set_rows(ctx, {});
}

void ColourField::set_rows(ocl::Context& ctx, const std::vector<uint32_t>& rows) {
  if (vertices_ == 0) throw std::logic_error("colour field: set_points before set_rows");
  forwarded_ = false;
  live_count_ = 0;
  if (rows.empty() && all_rows_) return;  // the identity list is already on the device
  std::vector<uint32_t> list = rows;
  if (list.empty()) {
    list.resize(vertices_);
    for (size_t v = 0; v < vertices_; ++v) list[v] = uint32_t(v);
  }
  for (size_t i = 0; i < list.size(); ++i)
    if (list[i] >= vertices_)
      throw std::invalid_argument("colour field: row " + std::to_string(i) + " is vertex " +
                                  std::to_string(list[i]) + " of " + std::to_string(vertices_));
  if (rows_.size() < list.size()) rows_ = ocl::Buffer<uint32_t>(ctx, list.size(), "colour rows");
  rows_.upload(ctx.queue(), list.data(), list.size());
  active_ = list.size();
  all_rows_ = rows.empty();
}

size_t ColourField::bytes_per_point() const {
  // Per Linear layer: its output, the activation's output and both gradients (4 floats per
  // unit), plus the encoding and the skip concatenations: a generous bound.
  size_t floats = 4 * config_.encoded_input() + 6;
  for (const auto& [in, out] : config_.layer_shapes()) floats += 4 * (in + out);
  return floats * sizeof(float);
}

size_t ColourField::chunk_points(const ocl::Context& ctx) const {
  if (chunk_override_ > 0) return chunk_override_;
  const auto& d = ctx.device();
  // A quarter of the memory for the activations, and no tensor over the largest allocation.
  const size_t by_memory = size_t(d.global_mem_bytes / 4) / bytes_per_point();
  const size_t widest = std::max<size_t>(config_.hidden + config_.encoded_input(), 1) * sizeof(float);
  const size_t by_alloc = size_t(d.max_alloc_bytes) / widest;
  return std::max<size_t>(1024, std::min(by_memory, by_alloc));
}

void ColourField::run_chunk(ocl::Context& ctx, size_t start, size_t count) {
  input_.reshape(ctx, count, 6, 1, "colour input");
  pack_.set_args(positions_, normals_, rows_, input_.buffer(), nn::u32(start), nn::u32(count));
  pack_.launch1d(ctx.queue(), count, nn::kLocal);
  const nn::Tensor& out = mlp_->forward(ctx, input_);
  scatter_.set_args(out.buffer(), rows_, colours_, nn::u32(start), nn::u32(count));
  scatter_.launch1d(ctx.queue(), count, nn::kLocal);
  live_start_ = start, live_count_ = count;
}

const ocl::Buffer<float>& ColourField::forward(ocl::Context& ctx) {
  if (vertices_ == 0) throw std::logic_error("colour field: set_points before forward");
  const size_t chunk = chunk_points(ctx);
  for (size_t start = 0; start < active_; start += chunk)
    run_chunk(ctx, start, std::min(chunk, active_ - start));
  forwarded_ = true;
  return colours_;
}

std::vector<float> ColourField::forward(ocl::Context& ctx, const std::vector<float>& positions,
                                        const std::vector<float>& normals) {
  set_points(ctx, positions, normals);
  return forward(ctx).download(ctx.queue());
}

void ColourField::backward(ocl::Context& ctx, const ocl::Buffer<float>& d_colours) {
  if (!forwarded_) throw std::logic_error("colour field: backward before forward");
  if (d_colours.size() < 3 * vertices_)
    throw std::invalid_argument("colour field backward: " + d_colours.describe() + " is smaller than " +
                                std::to_string(vertices_) + " vertices x 3");
  const size_t chunk = chunk_points(ctx);
  const size_t chunks = (active_ + chunk - 1) / chunk;
  // Last chunk first: its activations are still in the MLP; the others are recomputed.
  for (size_t c = chunks; c-- > 0;) {
    const size_t start = c * chunk, count = std::min(chunk, active_ - start);
    if (start != live_start_ || count != live_count_) run_chunk(ctx, start, count);
    d_output_.reshape(ctx, count, 3, 1, "colour dL/dc");
    slice_.set_args(d_colours, rows_, d_output_.buffer(), nn::u32(start), nn::u32(count));
    slice_.launch1d(ctx.queue(), count, nn::kLocal);
    mlp_->backward(ctx, d_output_);
  }
}

nlohmann::json ColourField::checkpoint_config() const {
  return {{"network", "colour"}, {"mlp", config_.to_json()}};
}

void ColourField::save(ocl::Context& ctx, const std::filesystem::path& file, nn::Adam& adam) const {
  nn::save_checkpoint(ctx, file, store_, adam, checkpoint_config());
}

std::uint64_t ColourField::load(ocl::Context& ctx, const std::filesystem::path& file, nn::Adam& adam) {
  return nn::load_checkpoint(ctx, file, store_, adam, checkpoint_config());
}

}  // namespace ctrlavatar::render
