#pragma once
// The texture preset the stage tests train with: the shipped `cpu` preset with a small colour
// field (3 × 64, no skip), 40² views and a short warm start (20 batches of 256 vertices), so a
// step takes a fraction of a second; `scale` sets the schedule (4 + 10·frames steps at 0.02).
#include <nlohmann/json.hpp>

#include "host/stages/train_texture.hpp"

namespace ctrlavatar::test {

inline nlohmann::json tiny_texture_preset(double scale = 0.02) {
  nlohmann::json p = nlohmann::json::parse(render::texture_preset_text("cpu"));
  p["name"] = "test-tiny";
  p["resolution"] = 40;
  p["scale"] = scale;
  p["checkpoint_every"] = 3;
  p["log_every"] = 1;
  p["warm_start"] = {{"steps", 20}, {"batch", 256}, {"max_distance", 0.02}};
  p["network"]["hidden"] = 64;
  p["network"]["layers"] = 3;
  p["network"]["skip"] = nlohmann::json::array();
  return p;
}

}  // namespace ctrlavatar::test
