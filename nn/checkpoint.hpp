#pragma once
// Checkpoints: parameters + Adam state (m, v, step) + the model's config JSON, in one file.
//
// Layout (little-endian): "CTRLAVCK" · u32 version (1) · u32 0 · u64 H · H bytes of header JSON
// {"step", "config", "parameters": N, "tensors": [{"name","offset","count","group"}...],
//  "sections": ["params","adam_m","adam_v"]} · 3·N float32 · SHA-256 of everything before it.
// Written to a temporary name beside the target and renamed, so a crash never leaves a half file.
// Loading checks, in order: magic, version, size (truncation), checksum, config, and every tensor
// of the model against the file's table; any failure throws CheckpointError naming the file and,
// where one is at fault, the tensor. Nothing is changed on the device unless all checks pass.
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "host/ocl/context.hpp"
#include "nn/optimizer.hpp"
#include "nn/parameters.hpp"

namespace ctrlavatar::nn {

class CheckpointError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

constexpr std::uint32_t kCheckpointVersion = 1;

void save_checkpoint(ocl::Context& ctx, const std::filesystem::path& file, const ParameterStore& store,
                     Adam& adam, const nlohmann::json& config);

// Loads into `store` and `adam` (which must have the same layout); `config` must equal the file's.
// Returns the file's step (also set on adam).
std::uint64_t load_checkpoint(ocl::Context& ctx, const std::filesystem::path& file, ParameterStore& store,
                              Adam& adam, const nlohmann::json& config);

}  // namespace ctrlavatar::nn
