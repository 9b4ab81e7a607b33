#pragma once
// How well an avatar's occupancy separates inside from outside near a scan: points drawn as the
// training samples are (scan points pushed off by N(0, 1 cm), body and face), with another seed,
// kept where they lie within `band` of the scan surface, labelled by winding number, and scored
// through the same path training uses (Broyden roots through LBS, the best valid root's logit):
//   balanced accuracy = ½ (inside points with logit > 0 / inside + outside with logit ≤ 0 / outside).
// The band is where the surface's placement is decided; far points are easy and would hide errors.
#include <cstdint>
#include <vector>

#include "geometry/avatar/avatar_model.hpp"
#include "geometry/avatar/training_data.hpp"

namespace ctrlavatar::geometry {

struct AccuracyOptions {
  size_t points_per_frame = 2000;
  float band = 0.01f;         // metres from the scan surface
  std::uint64_t seed = 7919;  // other than the training seeds
  BroydenOptions broyden = training_broyden_options();
};

struct OccupancyAccuracy {
  double balanced = 0, inside_rate = 0, outside_rate = 0;
  size_t inside = 0, outside = 0, no_root = 0;
};

OccupancyAccuracy occupancy_accuracy(ocl::Context& ctx, AvatarModel& model, const TrainingSubject& subject,
                                     const std::vector<TrainingFrame>& frames,
                                     const AccuracyOptions& options = {});

}  // namespace ctrlavatar::geometry
