// ctrlavatar: controllable, animatable human avatars on any OpenCL device.
#include <cstdlib>
#include <iostream>

#include "host/cli/commands.hpp"

int main(int argc, char** argv) {
  using namespace ctrlavatar::cli;
  CLI::App app{"ctrlavatar: controllable, animatable human avatars on any OpenCL device"};
  app.require_subcommand(1);
  GlobalOptions g;
  app.add_option("--device", g.device,
                 "OpenCL device: an index from `ctrlavatar devices`, cpu, gpu, or part of its name "
                 "(default: $CTRLAVATAR_DEVICE, else the first GPU, else the PoCL CPU device)");
  app.add_flag("--no-cache", g.no_cache, "do not read or write the on-disk program cache (as CTRLAVATAR_NO_CACHE=1)");
  app.set_version_flag("--version", "ctrlavatar 0.1.0");

  Action action;
  add_devices_command(app, g, action);
  add_smoke_command(app, g, action);
  add_check_command(app, g, action);
  add_view_command(app, g, action);
  add_synth_command(app, g, action);
  add_extract_command(app, g, action);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (g.no_cache) setenv("CTRLAVATAR_NO_CACHE", "1", 1);
  try {
    return action ? action() : 0;
  } catch (const std::exception& e) {
    std::cerr << "ctrlavatar: error: " << e.what() << '\n';
    return 1;
  }
}
