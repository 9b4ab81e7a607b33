#pragma once
// The built-in SMPL-X skeleton: the 55 SMPL-X joints (names, hierarchy, parameter layout) at the
// positions of an adult of 1.70 m in SMPL-X's T-pose (Y-up, facing +Z, left on +X, metres, soles on
// y = 0), needing no file. It has no mesh (geometry/body/builtin_body skins one to it); it serves
// as the SMPL-X side of retargeting: BVH → SMPL-X motion, SMPL-X poses → any rig.
#include "geometry/body/smplx_model.hpp"

namespace ctrlavatar::geometry {

// Joints only: `body.template_vertices` is empty. Deterministic; proportions within 15% of the
// MakeHuman base body (thigh, shank, upper arm, forearm, hip and shoulder width, trunk, neck, foot).
SmplxModel builtin_smplx_skeleton();

}  // namespace ctrlavatar::geometry
