#include "geometry/fields/skinning_field.hpp"

#include <chrono>
#include <random>

#include "host/base/errors.hpp"
#include "host/ocl/kernel_profile.hpp"
#include "nn/loss.hpp"
#include "nn/optimizer.hpp"

namespace ctrlavatar::geometry {

nn::KinematicTree kinematic_tree(const BodyModel& model) {
  std::vector<int> parents(model.joint_count());
  for (size_t j = 0; j < model.joint_count(); ++j) parents[j] = model.joints[j].parent;
  return nn::KinematicTree(parents);
}

SkinningField::SkinningField(ocl::Context& ctx, nn::ParameterStore& store, const nn::MlpConfig& config,
                             nn::KinematicTree tree, const std::string& prefix)
    : tangents_(ctx, {0, 1, 2}) {
  if (config.input != 3 || config.output != tree.logits())
    throw ArgumentError("skinning field: the MLP maps " + std::to_string(config.input) + " -> " +
                        std::to_string(config.output) + ", the rig needs 3 -> " +
                        std::to_string(tree.logits()));
  mlp_ = std::make_unique<nn::Mlp>(ctx, store, config, prefix);
  softmax_ = std::make_unique<nn::HierarchicalSoftmax>(ctx, std::move(tree));
}

const nn::Tensor& SkinningField::evaluate(ocl::Context& ctx, const nn::Tensor& x, bool with_jacobian) {
  ocl::ProfilePhase phase(kProfilePhase);
  const nn::Tensor& in = with_jacobian ? tangents_.seed(ctx, x) : x;
  return softmax_->forward(ctx, mlp_->forward(ctx, in));
}

const nn::Tensor& SkinningField::weights(ocl::Context& ctx, const nn::Tensor& x) {
  if (!fused_checked_) {
    fused_checked_ = true;
    if (nn::FusedMlpForward::supports(*mlp_)) fused_ = std::make_unique<nn::FusedMlpForward>(ctx, *mlp_);
  }
  if (!fused_ || x.slabs() != 1) return evaluate(ctx, x, false);
  ocl::ProfilePhase phase(kProfilePhase);
  return softmax_->forward(ctx, fused_->forward(ctx, x));
}

void SkinningField::backward(ocl::Context& ctx, const nn::Tensor& d_weights) {
  ocl::ProfilePhase phase(kProfilePhase);
  mlp_->backward(ctx, softmax_->backward(ctx, d_weights));
}

SkinningFitReport fit_to_body(ocl::Context& ctx, SkinningField& field, nn::ParameterStore& store,
                              const BodyModel& model, int steps, size_t batch, float lr, float jitter,
                              std::uint64_t seed) {
  const auto t0 = std::chrono::steady_clock::now();
  const size_t V = model.vertex_count(), J = model.joint_count();
  if (field.joints() != J) throw ArgumentError("skinning fit: the field and the body have different joints");
  const Eigen::MatrixXd dense = model.weights.to_dense(J);
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> noise(0.0f, jitter);
  nn::Adam adam(ctx, store, nn::AdamOptions{lr});
  nn::Loss mse(ctx, nn::LossKind::MSE);
  nn::Tensor x(ctx, batch, 3, 1, "skinning fit points"), target(ctx, batch, J, 1, "skinning fit targets");
  std::vector<float> hx(3 * batch), ht(batch * J);
  ocl::Buffer<float> loss_value(ctx, 1, "skinning fit loss");
  SkinningFitReport report;
  for (int step = 0; step < steps; ++step) {
    for (size_t i = 0; i < batch; ++i) {
      const size_t v = rng() % V;
      const float s = (i % 2 == 0) ? 0.0f : 1.0f;  // half exactly on the surface, half jittered
      for (int k = 0; k < 3; ++k)
        hx[3 * i + k] = float(model.template_vertices(Eigen::Index(v), k)) + s * noise(rng);
      for (size_t j = 0; j < J; ++j) ht[i * J + j] = float(dense(Eigen::Index(v), Eigen::Index(j)));
    }
    x.upload(ctx.queue(), hx);
    target.upload(ctx.queue(), ht);
    store.zero_grad(ctx.queue());
    const nn::Tensor& w = field.evaluate(ctx, x);
    nn::LossInputs in;
    in.prediction = &w;
    in.target = &target;
    if (step + 1 == steps) {
      report.final_loss = mse.forward(ctx, in);
    } else {
      mse.forward_into(ctx, in, loss_value);  // no host round trip on the other steps
    }
    field.backward(ctx, mse.backward(ctx));
    adam.step(ctx);
  }
  // The fitted error at every body vertex.
  std::vector<float> all(3 * V);
  for (size_t v = 0; v < V; ++v)
    for (int k = 0; k < 3; ++k) all[3 * v + k] = float(model.template_vertices(Eigen::Index(v), k));
  nn::Tensor xv(ctx, all, V, 3, 1, "body vertices");
  const auto w = field.evaluate(ctx, xv).download(ctx.queue());
  double sum = 0;
  for (size_t v = 0; v < V; ++v) {
    double row = 0;
    for (size_t j = 0; j < J; ++j) {
      const double e = std::fabs(double(w[v * J + j]) - dense(Eigen::Index(v), Eigen::Index(j)));
      row += e;
      report.max_abs_error = std::max(report.max_abs_error, e);
    }
    sum += row;
  }
  report.mean_abs_error = sum / double(V);
  report.steps = steps;
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

}  // namespace ctrlavatar::geometry
