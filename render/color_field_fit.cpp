#include "render/color_field_fit.hpp"

#include <chrono>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include "nn/optimizer.hpp"

namespace ctrlavatar::render {

VertexColourFitReport fit_vertex_colours(ocl::Context& ctx, ColourField& field,
                                         const std::vector<float>& positions,
                                         const std::vector<float>& normals, const std::vector<float>& targets,
                                         const std::vector<std::uint8_t>& has_target,
                                         const VertexColourFitOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  const size_t V = positions.size() / 3;
  if (positions.size() % 3 || V == 0)
    throw std::invalid_argument("vertex colour fit: positions: " + std::to_string(positions.size()) +
                                " values, expected a positive multiple of 3");
  if (normals.size() != positions.size() || targets.size() != positions.size())
    throw std::invalid_argument("vertex colour fit: " + std::to_string(V) + " vertices, but " +
                                std::to_string(normals.size()) + " normal and " +
                                std::to_string(targets.size()) + " target values");
  if (!has_target.empty() && has_target.size() != V)
    throw std::invalid_argument("vertex colour fit: has_target has " + std::to_string(has_target.size()) +
                                " flags for " + std::to_string(V) + " vertices");
  if (options.batch == 0) throw std::invalid_argument("vertex colour fit: batch must be positive");
  std::vector<size_t> pool;
  for (size_t v = 0; v < V; ++v) {
    if (!has_target.empty() && !has_target[v]) continue;
    for (int k = 0; k < 3; ++k) {
      const float t = targets[3 * v + size_t(k)];
      if (!(t >= 0.0f && t <= 1.0f))
        throw std::invalid_argument("vertex colour fit: target of vertex " + std::to_string(v) + " is " +
                                    std::to_string(t) + ", outside [0, 1]");
    }
    pool.push_back(v);
  }
  if (pool.empty()) throw std::invalid_argument("vertex colour fit: no vertex has a target");

  VertexColourFitReport report;
  report.vertices = pool.size();
  nn::AdamOptions adam_options;
  adam_options.lr = options.lr;
  adam_options.clip_norm = 0.0f;
  nn::Adam adam(ctx, field.store(), adam_options);
  std::mt19937_64 rng(options.seed);  // the engine is specified by the standard: same batches everywhere
  const size_t B = options.batch;
  std::vector<float> bp(3 * B), bn(3 * B), bt(3 * B), grad(3 * B);
  ocl::Buffer<float> d_colours(ctx, 3 * B, "vertex fit dL/dc");
  auto& q = ctx.queue();
  for (size_t step = 0; step < options.steps; ++step) {
    for (size_t i = 0; i < B; ++i) {
      const size_t v = pool[size_t(rng() % pool.size())];
      for (int k = 0; k < 3; ++k) {
        bp[3 * i + size_t(k)] = positions[3 * v + size_t(k)];
        bn[3 * i + size_t(k)] = normals[3 * v + size_t(k)];
        bt[3 * i + size_t(k)] = targets[3 * v + size_t(k)];
      }
    }
    field.set_points(ctx, bp, bn);
    field.store().zero_grad(q);
    const std::vector<float> c = field.forward(ctx).download(q);
    double sum = 0;
    const double scale = 2.0 / double(3 * B);
    for (size_t j = 0; j < 3 * B; ++j) {
      const double r = double(c[j]) - double(bt[j]);
      sum += r * r;
      grad[j] = float(scale * r);
    }
    const double mse = sum / double(3 * B);
    if (!std::isfinite(mse))
      throw std::runtime_error("vertex colour fit: step " + std::to_string(step + 1) +
                               ": the loss is not finite");
    if (step == 0) report.first_mse = mse;
    report.last_mse = mse;
    d_colours.upload(q, grad.data(), grad.size());
    field.backward(ctx, d_colours);
    adam.step(ctx);
    ++report.steps;
  }
  q.finish();
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

}  // namespace ctrlavatar::render
