// See occupancy_fit.hpp. The pool is labelled once (one winding-number pass, Barnes-Hut β = 4, within
// 0.02 of the exact value: only points within a hair of the surface can get the wrong label); every
// step uploads one batch, queues forward, BCE, backward and Adam, and reads back only the loss of
// the last 20 steps.
#include "geometry/mesh/occupancy_fit.hpp"

#include <algorithm>
#include <chrono>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>

#include "geometry/mesh/metrics.hpp"
#include "geometry/mesh/winding_number.hpp"
#include "nn/loss.hpp"
#include "nn/optimizer.hpp"
#include "nn/tensor.hpp"

namespace ctrlavatar::geometry {

OccupancyFitReport fit_occupancy(ocl::Context& ctx, nn::Mlp& mlp, nn::ParameterStore& store,
                                 const TriangleMesh& mesh, const OccupancyFitOptions& o) {
  if (o.steps == 0) throw std::invalid_argument("fit_occupancy: steps: must be at least 1");
  if (o.batch == 0) throw std::invalid_argument("fit_occupancy: batch: must be at least 1");
  if (o.pool_points < o.batch)
    throw std::invalid_argument("fit_occupancy: pool_points: " + std::to_string(o.pool_points) +
                                " is smaller than the batch " + std::to_string(o.batch));
  if (o.sigmas.empty()) throw std::invalid_argument("fit_occupancy: sigmas: empty");
  if (!(o.box.upper.array() > o.box.lower.array()).all())
    throw std::invalid_argument("fit_occupancy: box: upper must exceed lower");
  const auto problems = structural_problems(mesh, 1);
  if (!problems.empty())
    throw std::invalid_argument("fit_occupancy: mesh: " + problems[0].element + ": " + problems[0].message);

  // ---- the pool: near-surface and uniform points, labelled once ----
  const size_t P = o.pool_points;
  const size_t near = std::min(P, static_cast<size_t>(o.near_fraction * static_cast<double>(P)));
  std::vector<float> xyz(3 * P);
  {
    const SurfaceSamples s =
        sample_surface(mesh_vertices(mesh), mesh_triangles(mesh), std::max<size_t>(near, 1), o.seed);
    std::mt19937_64 rng(o.seed * 0x9E3779B97F4A7C15ull + 17);
    std::normal_distribution<double> gauss(0.0, 1.0);
    for (size_t i = 0; i < near; ++i) {
      const double sigma = o.sigmas[i % o.sigmas.size()];
      for (int a = 0; a < 3; ++a)
        xyz[3 * i + a] = static_cast<float>(s.points(static_cast<Eigen::Index>(i), a) + sigma * gauss(rng));
    }
    for (size_t i = near; i < P; ++i)
      for (int a = 0; a < 3; ++a) {
        std::uniform_real_distribution<double> u(o.box.lower[a], o.box.upper[a]);
        xyz[3 * i + a] = static_cast<float>(u(rng));
      }
  }
  std::vector<float> label(P);
  {
    WindingNumbers winding(ctx, mesh);
    const auto w = winding.evaluate(xyz);
    for (size_t i = 0; i < P; ++i) label[i] = w[i] > 0.5f ? 1.0f : 0.0f;
  }
  OccupancyFitReport report;
  report.steps = o.steps;
  report.inside_fraction = std::accumulate(label.begin(), label.end(), 0.0) / static_cast<double>(P);

  // ---- training ----
  auto& q = ctx.queue();
  const bool input_gradient = mlp.input_gradient();
  mlp.set_input_gradient(false);  // parameter gradients only
  nn::AdamOptions adam_options;
  adam_options.lr = o.lr;
  nn::Adam adam(ctx, store, adam_options);
  nn::Loss bce(ctx, nn::LossKind::BCEWithLogits);
  nn::Tensor x(ctx, o.batch, 3, 1, "fit points"), y(ctx, o.batch, 1, 1, "fit labels");
  std::vector<size_t> order(P);
  std::iota(order.begin(), order.end(), size_t{0});
  std::mt19937_64 shuffle(o.seed + 0x5851F42D4C957F2Dull);
  ocl::Buffer<float> unread(ctx, 1, "fit loss (unread)");
  std::vector<float> xb(3 * o.batch), yb(o.batch);
  size_t cursor = P;  // reshuffle before the first batch
  const size_t tail = std::min<size_t>(20, o.steps);
  double tail_sum = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (size_t step = 0; step < o.steps; ++step) {
    if (step == o.steps * 6 / 10 || step == o.steps * 85 / 100) adam.set_group_lr(0, adam.lr(0) * 0.3f);
    for (size_t b = 0; b < o.batch; ++b) {
      if (cursor == P) {
        std::shuffle(order.begin(), order.end(), shuffle);
        cursor = 0;
      }
      const size_t i = order[cursor++];
      std::copy_n(&xyz[3 * i], 3, &xb[3 * b]);
      yb[b] = label[i];
    }
    x.upload(q, xb);
    y.upload(q, yb);
    store.zero_grad(q);
    const nn::Tensor& logits = mlp.forward(ctx, x);
    const bool read = step == 0 || step + tail >= o.steps;
    if (read) {
      const double value = bce.forward(ctx, {&logits, &y, nullptr, nullptr});
      if (step == 0) report.first_loss = value;
      if (step + tail >= o.steps) tail_sum += value;
    } else {
      // The value is not needed: queue it without the blocking read.
      bce.forward_into(ctx, {&logits, &y, nullptr, nullptr}, unread);
    }
    mlp.backward(ctx, bce.backward(ctx));
    adam.step(ctx);
  }
  q.finish();
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  report.final_loss = tail_sum / static_cast<double>(tail);
  mlp.set_input_gradient(input_gradient);

  // ---- accuracy on a shuffled part of the pool ----
  const size_t A = std::min(o.accuracy_points, P);
  size_t right = 0;
  for (size_t start = 0; start < A; start += o.batch) {
    const size_t n = std::min(o.batch, A - start);
    std::vector<float> xa(3 * n);
    for (size_t b = 0; b < n; ++b) std::copy_n(&xyz[3 * order[start + b]], 3, &xa[3 * b]);
    nn::Tensor xt(ctx, xa, n, 3, 1, "fit accuracy points");
    const auto logits = mlp.forward(ctx, xt).download(q);
    for (size_t b = 0; b < n; ++b) right += (logits[b] > 0.0f) == (label[order[start + b]] > 0.5f);
  }
  report.pool_accuracy = A ? static_cast<double>(right) / static_cast<double>(A) : 0.0;
  return report;
}

}  // namespace ctrlavatar::geometry
