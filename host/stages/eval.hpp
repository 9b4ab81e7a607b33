#pragma once
// Everything `ctrlavatar eval AVATAR DATASET [--frames test|train|all] [--baseline AVATAR2]
// [--out metrics.json] [--images DIR]` does, as a library call (issue 17).
//
// Per selected frame f of the subject, with the scan S_f (read_training_scan: the body model's frame):
//   avatar    the avatar's canonical mesh posed for f: x_c = IDN⁻¹(x_o) then LBS with w(x_c) and
//             T_rel = T(f)·T(canonical)⁻¹ (geometry/avatar/avatar_posing.hpp), condition
//             frame_condition(pose_f)
//   idn_off   the same with the delta switched off, x_c = x_o (PosingOptions::bypass_delta)
//   baseline  another avatar (e.g. trained with --no-idn) posed the same way by its own body
//   expression_off  (an avatar with an IDN) the avatar posed with the expression coefficients of
//             its condition zeroed: what the trained expression condition gives the face
//   oracle    when DATASET/ground_truth/canonical.ply exists (synth): LBS of that fold-free truth.
//             It is in SMPL-X's ZERO pose (T-pose), not the Da pose, so each of its vertices takes the
//             skinning weights of the nearest vertex of the shaped body in the zero pose, and bones
//             T(f)·T(zero)⁻¹. The floor pure LBS can reach: what no skinning can explain is left.
// Each posed mesh M is measured against S_f with geometry/mesh/metrics.hpp (area-weighted
// samples, exact point-to-triangle distances): CD, CD-MAX (mm), NC, bounding-box IoU and volume IoU
// (generalised winding numbers), for all / hands / face. The part of a vertex (of M and of S_f) is
// that of the nearest vertex of the body fitted to f (pose_smplx of the frame's pose, the body's
// part_labels). For hands and face, iou_box is the IoU of the boxes of the part's vertices on M and
// S_f, and iou_volume is not defined (an open part bounds no volume): null in the JSON.
// The mean row averages each number over the frames where it was measured.
// Outputs: a table (terminal), metrics.json (docs/formats.md "Eval metrics") written through a
// temporary name, and per frame a PNG  avatar | scan | avatar coloured by its distance to the scan
// (blue 0 → green → red at colour_max_mm and beyond), front view, one scale for the three panels.
#include <array>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "geometry/avatar/avatar_posing.hpp"
#include "geometry/avatar/canonical_checks.hpp"
#include "geometry/mesh/metrics.hpp"
#include "geometry/mesh/triangle_mesh.hpp"
#include "host/ocl/context.hpp"

namespace ctrlavatar {

struct EvalRequest {
  std::filesystem::path avatar, dataset;
  std::string frames = "test";                 // "test", "train" or "all"
  std::filesystem::path baseline;              // empty: no baseline row
  std::filesystem::path out;                   // metrics.json; empty: not written
  std::filesystem::path images;                // folder of the side-by-side PNGs; empty: none
  geometry::MetricsOptions metrics;            // samples, seed, volume samples
  geometry::PosingOptions posing;              // bypass_delta is set per row
  int image_width = 1200, image_height = 600;  // all three panels
  double colour_max_mm = 20;                   // distance colour: red at this distance and beyond
};

constexpr std::array<const char*, 3> kEvalParts = {"all", "hands", "face"};

// One part's numbers; NaN: not measured (a part with no samples on either mesh; iou_volume of a part).
struct EvalPart {
  double cd_mm = 0, cd_max_mm = 0, nc = 0, iou_box = 0, iou_volume = 0;
};
using EvalParts = std::array<EvalPart, 3>;  // in kEvalParts order

// The fold region (issue 17: "the IDN earns its place"): the scan's garment vertices within
// kFoldRadius of the posed elbows and knees — every scan vertex there when the subject has no
// layer labels (ground_truth/canonical_layers.json, one per scan vertex, as synth writes) — and
// their mean distance to the posed mesh (exact point-to-triangle, capped at kFoldRadius). Pure
// LBS leaves the oracle's distance there; the avatar must stay below the --no-idn baseline and
// remove ≥ 30% of the oracle's.
constexpr double kFoldRadius = 0.1;  // metres
constexpr std::array<const char*, 4> kFoldJoints = {"left_elbow", "right_elbow", "left_knee", "right_knee"};

// How far the IDN's offset moves with the pose in the fold region, for the rows posed through an
// IDN (avatar, expression_off, a baseline trained with one): the mean over the canonical vertices
// within kFoldRadius of the fold joints in the canonical pose of ‖x_c(f) − x_c(rest)‖ in mm, x_c(rest)
// being IDN⁻¹ at the canonical pose's condition. The folds of a frame are what this part must carry
// (synth.json's LBS-unexplained mm near each joint); NaN for the other rows.
struct EvalFrame {
  std::string frame;
  EvalParts parts;
  double fold_mm = 0;  // NaN: no scan vertex in the fold region
  double idn_pose_offset_mm = std::numeric_limits<double>::quiet_NaN();
};

// The posing report of one frame (avatar, idn_off, baseline; not the oracle).
struct EvalPosing {
  std::string frame;
  size_t vertices = 0, not_converged = 0, newton_vertices = 0;
  int iterations = 0;
  double max_error_mm = 0, mean_error_mm = 0;                      // ‖D(x_c) − x_o‖ of the solve
  double max_reference_error_mm = 0, mean_reference_error_mm = 0;  // of the reference's one step
  double seconds = 0;
};

struct EvalRow {
  std::string name;  // "avatar", "idn_off", "baseline", "oracle", "expression_off"
  std::vector<EvalFrame> frames;
  EvalParts mean;
  double fold_mm = 0;  // mean over the frames that have a fold region
  double idn_pose_offset_mm = std::numeric_limits<double>::quiet_NaN();  // mean over the frames
  std::vector<EvalPosing> posing;                                        // per frame; empty for the oracle
};

struct EvalReport {
  std::vector<EvalRow> rows;
  // The canonical meshes' acceptance (geometry/avatar/canonical_checks.hpp): "avatar", "baseline".
  std::vector<std::pair<std::string, geometry::CanonicalChecks>> canonical;
  std::vector<std::filesystem::path> images;
  bool fold_garment_only = false;  // the fold region holds garment vertices only (layer labels found)
  size_t fold_points = 0;          // scan vertices in the fold region, over all frames
  double seconds = 0;
  nlohmann::json json;  // what was (or would be) written to `out`
  std::string table;
  const EvalRow* row(const std::string& name) const;  // nullptr when absent
};

// A posed mesh against a scan, each with one part label per vertex (0 body, 1 face, 2/3 hands).
EvalParts eval_metrics(ocl::Context& ctx, const geometry::TriangleMesh& posed,
                       const std::vector<std::uint8_t>& posed_labels, const geometry::TriangleMesh& scan,
                       const std::vector<std::uint8_t>& scan_labels, const geometry::MetricsOptions& options);

// The mean over frames of each number, skipping the unmeasured (NaN when none measured it).
EvalParts eval_mean(const std::vector<EvalFrame>& frames);

// Throws LoadError naming the file for a bad avatar (or one without canonical.ply), subject or
// ground truth; ArgumentError for a bad --frames or a selection with no frames; std::runtime_error
// naming `out` or an image when it cannot be written.
EvalReport evaluate_avatar(ocl::Context& ctx, const EvalRequest& request, std::ostream& progress);

}  // namespace ctrlavatar
