#pragma once
// The body prior (geometry_preset.hpp PriorSettings): before training, the occupancy field learns
// the canonical body model's inside (fit_occupancy: BCE against winding-number labels near the
// surface and in the box) and the skinning field the body's weights at its canonical vertices (MSE,
// batches of vertices in a seeded order) — each with an Adam of its own, so the training
// optimizer starts fresh. Deterministic from the seed.
#include <cstdint>

#include "geometry/avatar/avatar_model.hpp"
#include "geometry/avatar/geometry_preset.hpp"
#include "geometry/avatar/training_data.hpp"
#include "geometry/mesh/occupancy_grid.hpp"

namespace ctrlavatar::geometry {

struct BodyPriorReport {
  double occupancy_accuracy = 0;                 // on the fit's own pool (0 when not run)
  double occupancy_loss = 0;                     // final BCE
  double skinning_first = 0, skinning_last = 0;  // MSE of the first and last batches
  double seconds = 0;
};

BodyPriorReport fit_body_prior(ocl::Context& ctx, AvatarModel& model, const CanonicalBody& body,
                               const GridBox& box, const PriorSettings& prior, std::uint64_t seed);

}  // namespace ctrlavatar::geometry
