#pragma once
// The skinning-weight field w(x_c) as the reference has it: an MLP (nn/configs/skinning.json,
// 5 x 128, Softplus(100), weight norm) whose J + gates logits go through the hierarchical softmax
// over the rig's kinematic tree. Evaluated with or without forward-mode tangents (dw/dx for the
// exact Jacobian of LBS), differentiable to its parameters; fit_to_body trains it to a body
// model's own weights (the initial field of training, and the accuracy reference for the grid).
#include <cstdint>
#include <memory>

#include "geometry/body/body_model.hpp"
#include "nn/fused_mlp.hpp"
#include "nn/hierarchical_softmax.hpp"
#include "nn/layers.hpp"
#include "nn/mlp.hpp"
#include "nn/parameters.hpp"

namespace ctrlavatar::geometry {

// The kinematic tree of a body model (its parents), for the hierarchical softmax.
nn::KinematicTree kinematic_tree(const BodyModel& model);

class SkinningField {
 public:
  // The profile phase (host/ocl/kernel_profile.hpp) of its evaluations and backward.
  static constexpr const char* kProfilePhase = "skinning field";
  // Declares the MLP's parameters in `store` (allocate the store afterwards, then initialize()).
  // The config's input must be 3 and its output tree.logits().
  SkinningField(ocl::Context& ctx, nn::ParameterStore& store, const nn::MlpConfig& config,
                nn::KinematicTree tree, const std::string& prefix = "skinning.");
  void initialize(ocl::Context& ctx, std::uint64_t seed) { mlp_->initialize(ctx, seed); }

  size_t joints() const { return softmax_->tree().joints(); }
  nn::Mlp& mlp() { return *mlp_; }

  // Weights at x (points x 3): points x J, one slab; with_jacobian: 4 slabs (w, dw/dx, dw/dy, dw/dz).
  // x must stay alive and unchanged until backward.
  const nn::Tensor& evaluate(ocl::Context& ctx, const nn::Tensor& x, bool with_jacobian = false);
  // Weights at x (points x 3, one slab) for inference: no backward may follow. Runs the MLP as one
  // fused kernel where its config allows (nn/fused_mlp.hpp: the reference 5 x 128 does), else the
  // layer-by-layer forward; the same values within float rounding. The Broyden steps after the
  // first use it.
  const nn::Tensor& weights(ocl::Context& ctx, const nn::Tensor& x);
  // Adds d(loss)/d(parameters) for the last evaluate(); d_weights has its shape (slabs included).
  void backward(ocl::Context& ctx, const nn::Tensor& d_weights);

 private:
  std::unique_ptr<nn::Mlp> mlp_;
  std::unique_ptr<nn::HierarchicalSoftmax> softmax_;
  std::unique_ptr<nn::FusedMlpForward> fused_;  // made on the first weights() where supported
  bool fused_checked_ = false;
  nn::UnitTangents tangents_;
};

struct SkinningFitReport {
  int steps = 0;
  double seconds = 0;
  double mean_abs_error = 0;  // |w_fit - w_body| over joints, averaged over every body vertex
  double max_abs_error = 0;   // the largest single weight error at a body vertex
  double final_loss = 0;
};

// Fits the field to the body's skinning weights: Adam on the MSE of the weights at body vertices
// and at points jittered around them by N(0, jitter) (which take the vertex's weights).
SkinningFitReport fit_to_body(ocl::Context& ctx, SkinningField& field, nn::ParameterStore& store,
                              const BodyModel& model, int steps = 1200, size_t batch = 1024, float lr = 5e-3f,
                              float jitter = 0.01f, std::uint64_t seed = 42);

}  // namespace ctrlavatar::geometry
