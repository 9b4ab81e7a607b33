#include "geometry/avatar/geometry_step.hpp"

#include <cmath>
#include <string>

#include "host/ocl/kernel_profile.hpp"

namespace ctrlavatar::geometry {

nn::AdamOptions reference_adam_options() {
  nn::AdamOptions o;
  o.lr = 1e-3f;
  o.clip_norm = 0.1f;
  return o;
}

GeometryStep::GeometryStep(ocl::Context& ctx, AvatarModel& model, LossWeights weights, nn::AdamOptions adam,
                           BroydenOptions broyden)
    : model_(model), loss_(ctx, weights, broyden), adam_(ctx, model.store(), adam), reducer_(ctx) {}

LossTerms GeometryStep::step(ocl::Context& ctx, const GeometryFrame& frame) {
  model_.store().zero_grad(ctx.queue());
  const LossTerms t = loss_.evaluate(ctx, model_, frame, true);
  const std::pair<const char*, double> terms[] = {{"occupancy", t.occupancy},
                                                  {"normal", t.normal},
                                                  {"bone", t.bone},
                                                  {"joint", t.joint},
                                                  {"surface", t.surface}};
  for (const auto& [name, value] : terms)
    if (!std::isfinite(value))
      throw NonFiniteLoss("geometry step " + std::to_string(adam_.steps() + 1) + ": the " + name +
                          " loss is " + std::to_string(value) + "; parameters left at the last step");
  // The gradient too (a NaN input can leave a loss finite, e.g. through a clamp, and still poison
  // the gradient): one deterministic reduction, read back; on failure the first bad view is named.
  ocl::ProfilePhase check_phase("gradient check");
  const float sumsq =
      reducer_.reduce(model_.store().grads(), ocl::ReduceOp::SumOfSquares, model_.store().size());
  if (!std::isfinite(sumsq)) {
    const auto g = model_.store().download_grads(ctx.queue());
    std::string where = "?";
    for (const auto& v : model_.store().views()) {
      bool bad = false;
      for (size_t k = v.offset; k < v.offset + v.count && !bad; ++k) bad = !std::isfinite(g[k]);
      if (bad) {
        where = v.name;
        break;
      }
    }
    throw NonFiniteLoss("geometry step " + std::to_string(adam_.steps() + 1) +
                        ": the gradient is not finite (first in " + where +
                        "); parameters left at the last step");
  }
  ocl::ProfilePhase adam_phase("adam");
  adam_.step(ctx);
  return t;
}

}  // namespace ctrlavatar::geometry
