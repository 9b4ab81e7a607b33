#pragma once
// The IDN's condition of one frame, as training builds it (geometry/avatar/training_data.cpp
// make_geometry_frame): pose_condition(θ_body, ψ) with θ_body the 21 body joints' axis-angles
// (63 values) and ψ the first 10 expression coefficients (zero where the pose has fewer).
// Shared by the stages that pose a trained avatar for a frame (eval, animate).
#include <vector>

#include "geometry/body/smplx_pose.hpp"

namespace ctrlavatar::geometry {

std::vector<float> frame_condition(const SmplxPose& pose);

}  // namespace ctrlavatar::geometry
