#pragma once
// What every test executable shares: one Context per process (so each program is built once),
// and helpers for test data and child processes.
#include <filesystem>
#include <string>
#include <vector>

#include "host/ocl/context.hpp"

namespace ctrlavatar::test {

// The device under test: $CTRLAVATAR_DEVICE if set, else the default choice (see device.hpp).
ocl::Context& context();

// ../shared beside the repository (the paper, specs and CC0 test data); empty if absent.
std::filesystem::path shared_dir();

// A fresh empty directory under the system temp dir, removed when the process exits.
std::filesystem::path temp_dir(const std::string& tag);

// Runs a shell command, returns its exit status and puts its stdout (and stderr) in `output`.
int run_command(const std::string& command, std::string& output);

// n uniform floats in [lo, hi), never exactly zero, deterministic from the seed.
std::vector<float> random_floats(size_t n, unsigned seed, float lo = -1.0f, float hi = 1.0f);

}  // namespace ctrlavatar::test
