#pragma once
// The geometry preset the stage tests train with: the shipped `cpu` preset shrunk until a step takes
// a fraction of a second on two cores (narrow networks, a few hundred points, a short body prior,
// extraction at 32³). Tests change what they need (steps, checkpoints, pools) on the result.
#include <cstddef>

#include <nlohmann/json.hpp>

#include "geometry/avatar/geometry_preset.hpp"

namespace ctrlavatar::test {

inline nlohmann::json tiny_geometry_preset(size_t steps, size_t checkpoint_every) {
  nlohmann::json p = nlohmann::json::parse(geometry::geometry_preset_text("cpu"));
  p["name"] = "test-tiny";
  auto& n = p["networks"];
  n["skinning"]["hidden"] = 32;
  n["skinning"]["layers"] = 2;
  n["occupancy"]["hidden"] = 48;
  n["occupancy"]["layers"] = 3;
  n["occupancy"]["skip"] = {2};
  n["f_cond"]["hidden"] = 16;
  n["f_delta"]["hidden"] = 64;
  n["f_delta"]["layers"] = 2;
  n["f_delta"]["skip"] = {1};
  p["sampling"] = {{"body", 300},    {"face", 100},   {"hand_each", 40}, {"uniform", 40},
                   {"surface", 200}, {"noise", 0.01}, {"padding", 0.2},  {"pools", 2}};
  p["frame"] = {{"normal_points", 40}, {"bone_points_per_bone", 1}, {"surface_vertices", 100}};
  p["training"]["steps"] = steps;
  p["training"]["points_per_step"] = 200;
  p["training"]["checkpoint_every"] = checkpoint_every;
  p["training"]["warmup_steps"] = 2;
  p["training"]["log_every"] = 1;
  p["prior"] = {{"occupancy_steps", 30}, {"skinning_steps", 30}, {"batch", 512}, {"lr", 0.001}};
  p["extraction"] = {{"resolution", 32}, {"base_resolution", 16}, {"padding", 0.1}, {"margin", 100}};
  return p;
}

}  // namespace ctrlavatar::test
