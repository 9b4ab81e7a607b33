// The command table and the one parse-and-run of `ctrlavatar`: global options before or after the
// command, usage errors exit 2, errors while running exit 1 with "ctrlavatar: error: ...".
#include <cstdio>
#include <cstdlib>
#include <iostream>

#include "host/cli/commands.hpp"
#include "host/ocl/kernel_profile.hpp"

namespace ctrlavatar::cli {

std::unique_ptr<ocl::Context> GlobalOptions::context() const { return ocl::Context::create(device); }

const std::vector<Command>& command_table() {
  static const std::vector<Command> table = {
      {"devices", "list every OpenCL platform and device and the one that would be chosen", add_devices},
      {"smoke", "build a kernel on the chosen device and check it against the host", add_smoke},
      {"check",
       "validate a subject folder (manifest, scans, poses, split); lists every problem, exit status 1 if any "
       "is an error",
       add_check},
      {"view", "draw a body model (SMPL-X .npz, skinned .glb/.gltf, or builtin) in a pose as a PNG",
       add_view},
      {"synth", "write a synthetic clothed, textured subject (scans, poses, ground truth, contact sheet)",
       add_synth},
      {"compare", "geometry metrics between two meshes (.ply/.obj, metres): CD, CD-MAX, NC, IoU",
       add_compare},
      {"extract", "extract the surface of an occupancy network as a binary PLY", add_extract},
      {"train-geometry", "train an avatar's geometry (skinning, occupancy, IDN) from a subject; resumable",
       add_train_geometry},
      {"eval",
       "measure a trained avatar posed for a subject's frames against its scans (CD, NC, IoU; idn_off, "
       "baseline, oracle rows)",
       add_eval},
      {"train-texture",
       "train an avatar's colour field on its canonical mesh from the subject's scans; resumable",
       add_train_texture},
      {"edit-texture",
       "paint on a render of an avatar (--render-view) and fine-tune its colour field from the painted views",
       add_edit_texture},
      {"animate", "pose an avatar along a motion: a PLY and renders per frame, the glb, the time per pose",
       add_animate},
      {"export",
       "write a body (builtin or SMPL-X .npz) or an avatar folder playing a motion as an engine-ready "
       "skinned glTF binary (.glb)",
       add_export},
      {"report",
       "write DIR/report.md and DIR/report.html from a demo folder (what is missing is named, with the stage "
       "that makes it)",
       add_report},
      {"demo",
       "the whole pipeline on the built-in subject into one folder with its report; exit 1 if the avatar "
       "misses a threshold",
       add_demo},
  };
  return table;
}

CLI::Option* add_up_axis_option(CLI::App& command, const std::string& names,
                                std::optional<geometry::UpAxis>& up, const std::string& help) {
  return command
      .add_option_function<std::string>(
          names,
          [&up](const std::string& v) {
            up = (v == "Z" || v == "z") ? geometry::UpAxis::Z : geometry::UpAxis::Y;
          },
          help)
      ->check(CLI::IsMember({"Y", "Z", "y", "z"}))
      ->type_name("Y|Z");
}

CLI::Option* add_own_poses_flag(CLI::App& command, bool& own_poses, const std::string& context) {
  return command.add_flag(
      "--own-poses", own_poses,
      context +
          ": the motion is the rig's own poses (a glTF subject's poses/fNNNN.json, transl in "
          "metres of the rig): transl is not scaled by the ratio of bone lengths, as it is for "
          "a motion made on another skeleton");
}

CLI::Option* add_image_size_option(CLI::App& command, const std::string& names, int& width, int& height,
                                   const std::string& help) {
  const CLI::Validator size(
      [](std::string& v) -> std::string {
        int w = 0, h = 0;
        char tail = 0;
        if (std::sscanf(v.c_str(), "%dx%d%c", &w, &h, &tail) != 2 || w < 16 || h < 16 || w > 8192 || h > 8192)
          return "must be WIDTHxHEIGHT between 16 and 8192, not '" + v + "'";
        return {};
      },
      "WxH");
  return command
      .add_option_function<std::string>(
          names,
          [&width, &height](const std::string& v) { std::sscanf(v.c_str(), "%dx%d", &width, &height); }, help)
      ->check(size)
      ->type_name("WxH");
}

int run(const std::vector<std::string>& args) {
  CLI::App app{"ctrlavatar: controllable, animatable human avatars on any OpenCL device"};
  app.require_subcommand(1);
  GlobalOptions g;
  app.add_option("--device", g.device,
                 "OpenCL device: an index from `ctrlavatar devices`, cpu, gpu, or part of its name "
                 "(default: $CTRLAVATAR_DEVICE, else the first GPU, else the PoCL CPU device)");
  app.add_flag("--no-cache", g.no_cache,
               "do not read or write the on-disk program cache (as CTRLAVATAR_NO_CACHE=1)");
  app.set_version_flag("--version", "ctrlavatar 0.1.0");
  Run chosen;
  for (const auto& c : command_table()) {
    CLI::App* sub = app.add_subcommand(c.name, c.summary);
    sub->fallthrough();  // --device and --no-cache after the command too
    Run run_command = c.add(*sub);
    sub->callback([&chosen, run_command] { chosen = run_command; });
  }
  std::vector<std::string> reversed(args.rbegin(),
                                    args.rend() - (args.empty() ? 0 : 1));  // CLI11 takes them last first
  try {
    app.parse(reversed);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);  // prints help, the version, or the usage error
    return code == 0 ? 0 : 2;
  }
  if (g.no_cache) setenv("CTRLAVATAR_NO_CACHE", "1", 1);
  try {
    const int code = chosen ? chosen(g) : 0;
    // CTRLAVATAR_PROFILE=1: where the device time of the command went, by phase and kernel.
    if (auto& profile = ocl::KernelProfile::global(); profile.enabled())
      std::cerr << "kernel profile (CTRLAVATAR_PROFILE):\n" << ocl::format_profile(profile.rows());
    return code;
  } catch (const std::exception& e) {
    std::cerr << "ctrlavatar: error: " << e.what() << '\n';
    return 1;
  }
}

}  // namespace ctrlavatar::cli
