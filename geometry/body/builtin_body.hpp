#pragma once
// The built-in body: an adult human generated deterministically in code (no file), skinned to the
// built-in SMPL-X skeleton (55 joints, SMPL-X names, hierarchy and parameter layout), so any SMPL-X
// pose drives it. Y-up, facing +Z, left on +X, metres, soles on y = 0, T-pose at rest.
// Built from a smooth implicit body (geometry/builtin_body_shape) by extract_isosurface and
// decimate; skinning weights, part labels, shape directions, expression blend shapes and a joint
// regressor are derived in code. The demo's and synth's default body.
#include "geometry/body/smplx_model.hpp"

namespace ctrlavatar::geometry {

// Generated once per process (thread-safe) and returned by reference.
const SmplxModel& builtin_body();
// A fresh generation (what builtin_body() holds), for checking that generation is deterministic.
SmplxModel make_builtin_body();

}  // namespace ctrlavatar::geometry
