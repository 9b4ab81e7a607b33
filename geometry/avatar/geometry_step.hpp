#pragma once
// One optimisation step of the geometry stage: zero the gradients, the five losses of one frame
// with their backward (avatar_loss.hpp), then Adam over every parameter of the avatar (skinning,
// occupancy, f_cond, f_delta: one ParameterStore) with global gradient-norm clipping — the
// reference's rates: lr 1e−3, clip 0.1 (REFERENCE.md "Geometry training"). A loss term that is not
// finite, or a gradient that is not, stops the step before the optimizer runs (the parameters stay
// as they were) and names the term or the first parameter view at fault.
#include <stdexcept>

#include "geometry/avatar/avatar_loss.hpp"
#include "host/ocl/reduce.hpp"
#include "nn/optimizer.hpp"

namespace ctrlavatar::geometry {

nn::AdamOptions reference_adam_options();  // lr 1e−3, clip 0.1

class NonFiniteLoss : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class GeometryStep {
 public:
  GeometryStep(ocl::Context& ctx, AvatarModel& model, LossWeights weights = {},
               nn::AdamOptions adam = reference_adam_options(),
               BroydenOptions broyden = training_broyden_options());
  // One step on one frame; returns the terms before the update.
  LossTerms step(ocl::Context& ctx, const GeometryFrame& frame);
  // The loss without a step (no gradient, parameters unchanged).
  LossTerms evaluate(ocl::Context& ctx, const GeometryFrame& frame) {
    return loss_.evaluate(ctx, model_, frame, false);
  }
  nn::Adam& adam() { return adam_; }

 private:
  AvatarModel& model_;
  GeometryLoss loss_;
  nn::Adam adam_;
  ocl::Reducer reducer_;
};

}  // namespace ctrlavatar::geometry
