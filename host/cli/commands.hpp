#pragma once
// The subcommands of the `ctrlavatar` tool. Each file in host/cli/ adds one to the app.
#include <CLI/CLI.hpp>

#include <functional>
#include <string>

namespace ctrlavatar::cli {

struct GlobalOptions {
  std::string device;  // --device: index, cpu/gpu, or name substring; empty: $CTRLAVATAR_DEVICE or default
  bool no_cache = false;
};

// Each adder registers a subcommand and the action to run when it is chosen; the action returns
// the process exit status.
using Action = std::function<int()>;
void add_devices_command(CLI::App& app, const GlobalOptions& g, Action& action);
void add_smoke_command(CLI::App& app, const GlobalOptions& g, Action& action);
void add_check_command(CLI::App& app, const GlobalOptions& g, Action& action);
void add_view_command(CLI::App& app, const GlobalOptions& g, Action& action);
void add_synth_command(CLI::App& app, const GlobalOptions& g, Action& action);
void add_extract_command(CLI::App& app, const GlobalOptions& g, Action& action);

}  // namespace ctrlavatar::cli
