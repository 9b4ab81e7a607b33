#pragma once
// Everything `ctrlavatar train-texture DATASET AVATAR` does, as a library call: the texture stage of
// CtrlAvatar (render/texture_step.hpp) on a trained avatar, geometry frozen.
//
//   ground truth  every training scan rendered from the 4 views (render/ground_truth.hpp: vertex
//                 colours, or its texture through its UVs), cameras fitted to the box of the scan
//                 and the posed avatar together, at the preset's resolution
//   avatar        the colour field on the canonical mesh M_o, posed to each training frame by
//                 IDN⁻¹ + LBS (geometry/avatar/frame_posing.hpp) — or, with lbs_only, by LBS of x_o
//                 alone: the reference's training (REFERENCE.md defect 2), kept to measure it
//   schedule      texture_schedule(frames, preset.scale): round(200·s) steps on frame 0, then
//                 round(500·s) epochs over the training frames (paper: s = 1)
// Every `checkpoint_every` steps and at the end the field's parameters and Adam's state go to
// checkpoints/step-NNNNNNN.ckpt and texture.json names it (checkpoint first, both atomic); resume
// loads it and continues the schedule at its step, bit-identical to an uninterrupted run (the
// frames are rebuilt identically; Adam's moments and step come from the checkpoint). A loss or
// gradient that is not finite stops the run with NonFiniteTextureLoss naming the step and frame.
//
// At the end (finish): the field evaluated once on the canonical mesh → canonical_colors.ply (in the
// avatar folder; the lbs-only run writes its own under texture/lbs-only/), then on every test frame
// (posed WITH the IDN either way: that is how the avatar is used) PSNR/SSIM per view beside
// the baselines — "nearest": each canonical vertex takes the colour of the nearest vertex of the
// closest training frame's scan (by body-pose distance), both posed to that frame; "grey": a
// constant 0.5 — into texture/metrics.json, and side-by-side PNGs (ours | truth | |difference|).
// Folder layout: docs/formats.md "texture/".
#include <cstdint>
#include <filesystem>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "geometry/mesh/triangle_mesh.hpp"
#include "host/ocl/context.hpp"
#include "render/metrics.hpp"

namespace ctrlavatar::render {

struct TexturePreset {
  std::string name = "custom";
  int resolution = 128;      // ground truth and renders, pixels per side (4 views)
  double half_window = 0.0;  // 0: views fitted to the subject; > 0: ±half_window m (reference: 1)
  double scale = 0.02;       // schedule scale: round(200·s) + round(500·s) epochs
  float lr = 5e-3f;
  std::string vgg_weights;  // empty: no perceptual term
  size_t checkpoint_every = 50, log_every = 10;
  std::uint64_t seed = 42;
  nlohmann::json network;  // the colour MLP (nn/mlp.hpp config; ColourField::validate)
  // Optional "warm_start" (render/color_field_fit.hpp; written only when steps > 0, so presets
  // without it keep their hashes): before the render loss, the field fitted for `steps` batches of
  // `batch` vertices to the colour of each canonical vertex's nearest scan vertex, taken from the
  // training frame whose scan is closest to it; vertices farther than max_distance (m) from every
  // scan have no target.
  size_t warm_start_steps = 0, warm_start_batch = 8192;
  double warm_start_max_distance = 0.02;
  nlohmann::json to_json() const;
  // Throws geometry::LoadError naming `file` and the field (unknown keys, missing keys, bad values).
  static TexturePreset from_json(const nlohmann::json& j, const std::string& file);
  std::string hash() const;  // SHA-256 of to_json().dump()
};

std::vector<std::string> texture_preset_names();  // {"cpu", "paper"}
std::string texture_preset_text(
    const std::string& name);  // the shipped JSON; std::invalid_argument if unknown
TexturePreset texture_preset(const std::string& name);
TexturePreset load_texture_preset(const std::filesystem::path& file);

struct TrainTextureRequest {
  std::filesystem::path dataset, avatar;
  std::string preset = "cpu";  // a shipped preset, unless `config` names a file
  std::filesystem::path config;
  bool resume = false;           // continue from the run's last checkpoint (its own preset)
  bool force = false;            // replace a texture run already there
  bool lbs_only = false;         // train posed by LBS only (the reference): into texture/lbs-only/
  bool finish = true;            // colours, test-frame metrics and renders once the steps are done
  size_t stop_after = 0;         // stop this run after this many steps, checkpointed (0: to the end)
  long long inject_nan_at = -1;  // test-only: poison a parameter before this step
  bool terminal = false;
};

struct ModeMetrics {
  std::vector<std::string> frames;
  std::vector<AppearanceMetrics> per_frame;
  double psnr = 0, ssim = 0;  // means over frames (of the per-frame means over views)
  nlohmann::json to_json() const;
};

struct TrainTextureReport {
  size_t steps_done = 0, steps = 0, steps_this_run = 0;
  double first_loss = 0, last_loss = 0, seconds = 0, seconds_per_step = 0;
  bool complete = false;
  std::optional<ModeMetrics> ours, nearest, grey;
  std::filesystem::path run_folder;  // texture/ or texture/lbs-only/
  std::string summary;
};

TrainTextureReport train_texture(ocl::Context& ctx, const TrainTextureRequest& request,
                                 std::ostream& progress);

// ---- shared with edit-texture (host/stages/edit_texture.hpp) ----

// The canonical mesh's unit vertex normals: its own when it has them, else area-weighted ones.
std::vector<float> canonical_normals(const geometry::TriangleMesh& canonical);
// The mesh with the colours (V×3 in [0, 1], rounded to 8 bits) and normals → `ply` (atomic).
void write_canonical_colours(const std::filesystem::path& ply, const geometry::TriangleMesh& canonical,
                             const std::vector<float>& normals, const std::vector<float>& colours);

// The avatar's texture state: texture/texture.json, its preset, and the field's current checkpoint
// (an edit's, "edit.checkpoint", when edit-texture made one; else training's). Throws LoadError
// naming texture.json and the field when it is missing, incomplete or names a missing file.
struct TextureRun {
  std::filesystem::path manifest_file, checkpoint;
  nlohmann::json manifest;
  TexturePreset preset;
};
TextureRun load_texture_run(const std::filesystem::path& avatar);

}  // namespace ctrlavatar::render
