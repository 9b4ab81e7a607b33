#pragma once
// The geometry stage's settings: one JSON file (a preset shipped with the program, or a copy of one
// edited and passed with --config) holds everything a run depends on — the four networks' configs,
// the training samples per frame, the loss weights, the optimizer, Broyden and the extraction — with
// fixed step and point counts (never a wall-clock stop). Its hash (SHA-256 of the canonical JSON) is
// recorded in the avatar, so a result names exactly the settings it was trained with.
//
// Samples. Each training frame has `sampling.pools` sample sets (the same settings, seeds
// seed + 0, 1, …; cached by geometry/dataset's SampleCache); step s trains frame s mod F on pool
// (s / F) mod pools and, when training.points_per_step > 0, on that many of its occupancy points
// drawn without replacement (deterministic from the seed and the step).
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "geometry/avatar/avatar_model.hpp"
#include "geometry/avatar/training_data.hpp"
#include "geometry/dataset/point_sampling.hpp"

namespace ctrlavatar::geometry {

struct ExtractionSettings {
  int resolution = 256, base_resolution = 32;
  float padding = 0.1f;  // metres around the canonical body's box
  double margin = 100;   // the keep rule's Lipschitz margin, logits per metre (occupancy_grid.hpp)
  // 0: the marched mesh as it is; else quadric-decimated to this many vertices (a fine grid's
  // surface at a coarse grid's vertex count: the normals of the fine one, the cost of the coarse
  // one in every later stage). Optional in the JSON (absent: 0).
  size_t decimate_to = 0;
  // Where the canonical mesh's hands come from: "field" (the occupancy field's own surface) or
  // "body" (the body model's hands blended in past the wrists, geometry/avatar/body_hands.hpp).
  // Optional in the JSON (absent: "field").
  std::string hands = "field";
};

// Our addition to the reference (off in `paper`): start from the body instead of a sphere and
// uniform weights. Before the first step, the occupancy field is fitted to the canonical body
// model's inside (geometry/mesh/occupancy_fit.hpp) and the skinning field to the body's weights at
// its canonical vertices, each with an optimizer of its own; training then only has to learn what
// the clothing adds. Both happen before checkpoint 0, so resuming never repeats them.
struct PriorSettings {
  size_t occupancy_steps = 0, skinning_steps = 0;
  size_t batch = 2048;
  float lr = 1e-3f;
};

struct GeometryPreset {
  std::string name, description;
  nlohmann::json networks;  // {"skinning", "occupancy", "f_cond", "f_delta"}: nn::MlpConfig JSON
  // Optional "networks.fusion_frequencies": L of the IDN's PE_L(x_c) (AvatarConfig; f_cond's output
  // is 3·(1 + 2L) wide and f_delta's input twice that). Absent = 4, the reference's, and not written
  // then, so presets and avatars from before the key keep their hashes.
  size_t fusion_frequencies = 4;
  SamplingSettings sampling;
  size_t pools = 1;
  FrameSettings frame;
  size_t steps = 0, points_per_step = 0, checkpoint_every = 100, log_every = 10;
  float lr = 1e-3f, clip = 0.1f;
  // The rate at step s: linear warm-up from 0 over warmup_steps, then a cosine from lr down to
  // lr·final_lr_fraction at the last step (1: constant, the reference's).
  size_t warmup_steps = 0;
  float final_lr_fraction = 1.0f;
  float lr_at(size_t step) const;
  BroydenOptions broyden;
  LossWeights weights;
  ExtractionSettings extraction;
  PriorSettings prior;

  nlohmann::json to_json() const;
  // Every key is required and checked; an unknown key is an error (LoadError naming `file`).
  static GeometryPreset from_json(const nlohmann::json& j, const std::string& file);
  std::string hash() const;  // SHA-256 hex of to_json().dump()
  // The networks for a rig with this kinematic tree; the skinning output is set to the tree's logits.
  AvatarConfig avatar_config(const nn::KinematicTree& tree, bool idn) const;
};

std::vector<std::string> geometry_preset_names();  // the shipped presets: "cpu", "paper"
// A shipped preset by name (std::invalid_argument listing the names for an unknown one) or its JSON text.
GeometryPreset geometry_preset(const std::string& name);
const std::string& geometry_preset_text(const std::string& name);
GeometryPreset load_geometry_preset(const std::filesystem::path& file);

}  // namespace ctrlavatar::geometry
