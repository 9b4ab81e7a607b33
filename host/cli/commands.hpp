#pragma once
// The subcommands of `ctrlavatar`: one row per command in command_table() (host/cli/cli.cpp), one file
// per command in host/cli/ that adds its options, bound to an options struct of its own, and returns
// what runs it. A new command is one file and one row.
//
// Conventions every command follows (README): the one required input is positional (DATASET, AVATAR,
// BODY); optional inputs have one name everywhere (--body, --motion, --motion-up, --frame, --map);
// every output is --out, its format from the extension; --device and --no-cache go before or after
// the command. Exit status: 0 done, 1 an error while running, 2 a usage error.
#include <CLI/CLI.hpp>

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "geometry/body/body_model.hpp"
#include "host/ocl/context.hpp"

namespace ctrlavatar::cli {

struct GlobalOptions {
  std::string device;  // --device: index, cpu/gpu, or name substring; empty: $CTRLAVATAR_DEVICE or default
  bool no_cache = false;
  // The OpenCL context of every command that needs a device.
  std::unique_ptr<ocl::Context> context() const;
};

// Runs a parsed command; returns the exit status.
using Run = std::function<int(const GlobalOptions&)>;

struct Command {
  const char* name;
  const char* summary;
  Run (*add)(CLI::App& command);  // adds the command's options and returns what runs it
};
const std::vector<Command>& command_table();

// The whole command line, in-process (main() and the tests): args[0] is the program's name.
int run(const std::vector<std::string>& args);

Run add_devices(CLI::App& command);
Run add_smoke(CLI::App& command);
Run add_check(CLI::App& command);
Run add_view(CLI::App& command);
Run add_synth(CLI::App& command);
Run add_compare(CLI::App& command);
Run add_extract(CLI::App& command);
Run add_train_geometry(CLI::App& command);
Run add_demo(CLI::App& command);
Run add_train_texture(CLI::App& command);
Run add_export(CLI::App& command);
Run add_report(CLI::App& command);
Run add_animate(CLI::App& command);
Run add_eval(CLI::App& command);
Run add_edit_texture(CLI::App& command);

// Shared option types: an up axis (Y or Z, either case; empty: not given) and an image size (WxH).
CLI::Option* add_up_axis_option(CLI::App& command, const std::string& names,
                                std::optional<geometry::UpAxis>& up, const std::string& help);
// --own-poses: the motion is a glTF rig's own poses (its subject's poses/fNNNN.json), so its transl is
// not scaled by the ratio of bone lengths. `context` starts the help (what the flag applies to).
CLI::Option* add_own_poses_flag(CLI::App& command, bool& own_poses, const std::string& context);
CLI::Option* add_image_size_option(CLI::App& command, const std::string& names, int& width, int& height,
                                   const std::string& help);

}  // namespace ctrlavatar::cli
