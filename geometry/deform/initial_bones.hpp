#pragma once
// Initial bones for the deformer's root finding: per deformed point, the bones whose inverse
// transforms give Broyden its starting guesses x0 = T_b^-1 x_d (docs/kernels.md, deform_skinning_grid.cl).
//   - SMPL-X (REFERENCE.md): fixed lists per body part, 9 bones for the body, 3 for the face and
//     16 (wrist + 15 finger joints) per hand;
//   - any other rig: the largest skinning weights of the nearest posed body vertex, then their
//     parents and children, up to a limit.
#include <vector>

#include "geometry/body/body_model.hpp"
#include "host/ocl/context.hpp"

namespace ctrlavatar::geometry {

// The reference's training lists for SMPL-X's 55 joints.
const std::vector<int>& smplx_initial_bones(BodyPart part);

// count x slots joint indices (-1 in unused slots), for points x_d (count x 3) near a body posed
// as `posed_vertices` (V x 3, the model's vertices after skinning).
std::vector<int> initial_bones_from_nearest_vertex(ocl::Context& ctx, const BodyModel& model,
                                                   const std::vector<float>& posed_vertices,
                                                   const std::vector<float>& x_d, size_t slots = 8,
                                                   size_t top_weights = 4);

}  // namespace ctrlavatar::geometry
