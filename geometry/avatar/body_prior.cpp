#include "geometry/avatar/body_prior.hpp"

#include <algorithm>
#include <chrono>
#include <numeric>
#include <random>

#include "geometry/avatar/geometry_step.hpp"
#include "geometry/deform/lbs.hpp"
#include "geometry/mesh/occupancy_fit.hpp"

namespace ctrlavatar::geometry {

BodyPriorReport fit_body_prior(ocl::Context& ctx, AvatarModel& model, const CanonicalBody& body,
                               const GridBox& box, const PriorSettings& prior, std::uint64_t seed) {
  const auto start = std::chrono::steady_clock::now();
  BodyPriorReport report;
  if (prior.occupancy_steps > 0) {
    const TriangleMesh mesh = body.canonical_mesh();
    OccupancyFitOptions o;
    o.box = box;
    o.steps = prior.occupancy_steps;
    o.batch = prior.batch;
    o.pool_points = std::max<size_t>(prior.batch * 8, size_t(1) << 15);
    o.lr = prior.lr;
    o.seed = seed ^ 0x0cc0ull;
    o.accuracy_points = std::min<size_t>(o.pool_points, 8192);
    const OccupancyFitReport r = fit_occupancy(ctx, model.occupancy(), model.store(), mesh, o);
    report.occupancy_accuracy = r.pool_accuracy;
    report.occupancy_loss = r.final_loss;
  }
  if (prior.skinning_steps > 0) {
    const size_t V = body.shaped.vertex_count(), J = body.joint_count();
    const Eigen::MatrixXd w = body.shaped.weights.to_dense(J);
    LossWeights only_surface;
    only_surface.occupancy = only_surface.normal = only_surface.bone = only_surface.joint = 0;
    only_surface.surface = 1;
    nn::AdamOptions adam;
    adam.lr = prior.lr;
    GeometryStep step(ctx, model, only_surface, adam);
    GeometryFrame f;
    f.condition.assign(kConditionWidth, 0.0f);
    f.bones.resize(12 * J);
    for (size_t j = 0; j < J; ++j) to_affine12(Eigen::Matrix4d::Identity(), &f.bones[12 * j]);
    std::vector<size_t> order(V);
    std::iota(order.begin(), order.end(), size_t(0));
    std::mt19937_64 rng(seed ^ 0x5c1aull);
    const size_t batch = std::min(prior.batch, V);
    size_t next = V;  // reshuffle on the first step
    for (size_t s = 0; s < prior.skinning_steps; ++s) {
      f.surface_x_c.clear();
      f.surface_weights.clear();
      for (size_t k = 0; k < batch; ++k) {
        if (next == V) {
          std::shuffle(order.begin(), order.end(), rng);
          next = 0;
        }
        const size_t v = order[next++];
        f.surface_x_c.insert(f.surface_x_c.end(), &body.canonical_vertices[3 * v],
                             &body.canonical_vertices[3 * v] + 3);
        for (size_t j = 0; j < J; ++j)
          f.surface_weights.push_back(float(w(Eigen::Index(v), Eigen::Index(j))));
      }
      const LossTerms t = step.step(ctx, f);
      if (s == 0) report.skinning_first = t.surface;
      report.skinning_last = t.surface;
    }
  }
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

}  // namespace ctrlavatar::geometry
