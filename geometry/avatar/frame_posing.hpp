#pragma once
// Posing an avatar's canonical mesh to a training or test frame, for the stages after geometry
// (texture): the frame's pose → the IDN's 73-value condition (SMPL-X body_pose / π, then the first
// 10 expression coefficients, zero where absent: exactly what make_geometry_frame builds for
// training) and the bones relative to the canonical pose, then either
//   with the IDN  x_c = IDN⁻¹(x_o; condition), x_d = Σ_j w_j(x_c) T_j [x_c; 1]  (AvatarPoser), or
//   LBS only      x_d = Σ_j w_j(x_o) T_j [x_o; 1]                              (the reference's
//                 texture training, REFERENCE.md defect 2: no delta at all).
#include <cstdint>
#include <vector>

#include "geometry/avatar/avatar_model.hpp"
#include "geometry/avatar/avatar_posing.hpp"
#include "geometry/avatar/training_data.hpp"
#include "geometry/body/smplx_pose.hpp"
#include "host/ocl/context.hpp"

namespace ctrlavatar::geometry {

// The f_cond input of a pose (kConditionWidth values).
std::vector<float> frame_condition(const SmplxPose& pose);

// Body pose distance between two frames: the Euclidean norm of the difference of their 63
// body_pose axis-angle values (radians). Picks "the closest training frame" for baselines.
double body_pose_distance(const SmplxPose& a, const SmplxPose& b);

// The canonical mesh's vertices (V × 3, x_o) posed to `pose` of `body`: with the IDN through
// `poser` (its report in `report` when given), or by LBS of x_o when lbs_only. Chunked by the
// poser's chunk size (the device's memory).
std::vector<float> pose_canonical_mesh(ocl::Context& ctx, AvatarModel& model, AvatarPoser& poser,
                                       const CanonicalBody& body,
                                       const std::vector<float>& canonical_vertices, const SmplxPose& pose,
                                       bool lbs_only, PosingReport* report = nullptr);

}  // namespace ctrlavatar::geometry
