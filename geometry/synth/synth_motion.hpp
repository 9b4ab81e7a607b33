#pragma once
// Motion for `ctrlavatar synth`: the built-in sequence, or a file (BVH retargeted to SMPL-X, or
// SMPL-X motion in .npy/.npz/.json), always returned in SMPL-X layout in a Y-up frame, metres.
#include <cstdint>
#include <filesystem>
#include <optional>

#include "geometry/body/smplx_model.hpp"
#include "geometry/body/smplx_pose.hpp"

namespace ctrlavatar {

// A deterministic sequence of `frames` poses (SMPL-X layout, Y-up, metres; rest = T-pose): a walk
// (two steps, arms swinging), then arms rising with the elbows bending up to 120°, then a squat
// deepening to 90° at the hips and 110° at the knees, with the jaw and the expression changing
// throughout. `skeleton` (any SMPL-X-layout model) keeps the lower ankle at its rest height. The
// seed jitters amplitudes (±10%) and phases. frames = 1 gives the rest pose.
geometry::SmplxMotion builtin_motion(size_t frames, uint64_t seed, const geometry::SmplxModel& skeleton);

// A motion file: .bvh retargeted onto `skeleton`; .npy/.npz/.json read as SMPL-X motion (`up`:
// the capture frame when the file does not say). Every frame is converted to Y-up metres, about
// the skeleton's rest pelvis.
geometry::SmplxMotion load_motion(const std::filesystem::path& path, std::optional<geometry::UpAxis> up,
                                  const geometry::SmplxModel& skeleton);

// `count` frames spread evenly over the motion (all of them when it has no more).
geometry::SmplxMotion pick_frames(const geometry::SmplxMotion& motion, size_t count);

}  // namespace ctrlavatar
