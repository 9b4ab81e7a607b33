// `ctrlavatar demo [--out DIR] [--force] [--baseline] [--steps N]`: the whole pipeline on the
// built-in subject, into one folder with its report (host/stages/demo.hpp). Exit status 1 when the
// avatar misses an acceptance threshold (they are listed).
#include <unistd.h>

#include <iostream>

#include "host/cli/commands.hpp"
#include "host/stages/demo.hpp"

namespace ctrlavatar::cli {

Run add_demo(CLI::App& cmd) {
  auto request = std::make_shared<DemoRequest>();
  auto& r = *request;
  size_t steps = 0;
  auto steps_ptr = std::make_shared<size_t>(0);
  cmd.add_option("--out", r.out, "the demo folder (default demo-output)");
  cmd.add_flag("--force", r.force, "redo every stage (default: reuse what an earlier run finished)");
  cmd.add_flag("--baseline", r.baseline, "also train the --no-idn ablation (doubles the training time)");
  cmd.add_option("--steps", *steps_ptr,
                 "geometry steps instead of the preset's (a quick look; the thresholds still apply)");
  cmd.add_option("--preset", r.geometry_preset, "the geometry preset (default cpu)");
  (void)steps;
  return [request, steps_ptr](const GlobalOptions& g) {
    if (*steps_ptr > 0) request->geometry_steps = *steps_ptr;
    request->terminal = isatty(STDOUT_FILENO) != 0;
    auto ctx = g.context();
    const DemoReport report = run_demo(*ctx, *request, std::cout);
    std::cout << report.summary << '\n';
    for (const auto& f : report.failures) std::cout << "demo: FAILED: " << f << '\n';
    return report.ok() ? 0 : 1;
  };
}

}  // namespace ctrlavatar::cli
