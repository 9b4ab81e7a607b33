#pragma once
// Everything `ctrlavatar animate AVATAR --motion FILE [--motion-up Y|Z] [--fps 30] [--frames A:B]
// [--out DIR] [--views front,left]` does, as a library call.
//
// Motion: any file the one motion loader reads (BVH retargeted onto the avatar's body, SMPL-X
// .npz/.npy/.json; geometry/avatar/avatar_motion.hpp), the avatar's betas on every frame, resampled
// to --fps (slerp), then frames [A, B) of the resampled motion; the report says how long the file is
// and what is kept.
// Per pose, on the device (AvatarPoser, geometry/avatar/avatar_posing.hpp): x_c = IDN⁻¹(x_o) by the
// fixed point x_{k+1} = x_o − s·f_delta(x_k) (at most posing.max_iterations, until
// ‖D(x_c) − x_o‖ < posing.tolerance_m; Newton where it does not contract), the skinning weights
// w(x_c), LBS x_d = Σ_j w_j T_rel,j [x_c; 1]. The colours are pose-free: computed once
// (canonical_colors.ply, else grey: avatar_vertex_colours).
// Outputs under DIR:
//   frames/frame_NNNNNN.ply   the posed mesh (x_d, the canonical mesh's triangles, sRGB colours),
//                             N = the frame's index in the resampled motion
//   renders/VIEW_NNNNNN.png   the rasterizer's image from each view (front +Z, back −Z, left +X,
//                             right −X; orthographic, headlight-free two-sided Lambert shading)
//   avatar.glb                the export of the same frames (host/stages/export.hpp), from the
//                             poses computed here (skipped, and said so, beyond its size limit)
//   animate.json              the report below
#include <filesystem>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include "geometry/avatar/avatar_posing.hpp"
#include "host/stages/export.hpp"

namespace ctrlavatar::geometry {

struct AnimateRequest {
  std::filesystem::path avatar, motion, out;
  std::optional<UpAxis> motion_up;
  bool own_poses = false;  // the motion is a rig avatar's own poses (AvatarMotionRequest::own_poses)
  double fps = 30.0;       // resample to this rate
  size_t first = 0;        // frames [first, last) of the resampled motion
  std::optional<size_t> last;
  std::vector<std::string> views{"front"};  // front, back, left, right
  int resolution = 512;                     // square images
  bool glb = true;
  PosingOptions posing;           // iterations and tolerance of IDN⁻¹
  MorphCompressionOptions morph;  // the glb's morph targets
};

struct AnimateReport {
  std::string motion_summary, colour_source;
  size_t frames = 0, vertices = 0;
  double fps = 0;
  int max_iterations = 0;        // fixed-point updates of the slowest vertex, over frames
  size_t not_converged = 0;      // Σ over frames of the vertices that met no tolerance
  size_t newton_vertices = 0;    // Σ over frames of the vertices that went to Newton
  size_t weight_cache_hits = 0;  // Σ over frames of the vertices that reused the cached weights
  double max_round_trip_m = 0;   // max over frames of max ‖D(x_c) − x_o‖
  double mean_round_trip_m = 0;  // mean over frames of the mean
  // Per new pose, seconds: the mean over frames after the first (the first alone when only one).
  double idn_seconds = 0, idn_seconds_per_iteration = 0, weights_seconds = 0, lbs_seconds = 0,
         pose_seconds = 0;
  double first_pose_seconds = 0, render_seconds = 0, seconds = 0;
  std::vector<std::filesystem::path> plys, pngs;
  std::filesystem::path glb;  // empty when not written
  std::optional<ExportReport> export_report;
  std::string summary;
};

// Throws LoadError for an unreadable avatar or motion and std::invalid_argument for a bad view
// name or resolution. Progress: one line per frame for short motions, about every 5% for long ones.
AnimateReport animate_avatar(ocl::Context& ctx, const AnimateRequest& request, std::ostream& progress);

}  // namespace ctrlavatar::geometry
