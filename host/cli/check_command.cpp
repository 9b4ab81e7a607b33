// `ctrlavatar check DATASET`: validates a subject folder and reports every problem at once.
#include <iostream>

#include "host/cli/commands.hpp"
#include "host/stages/check.hpp"

namespace ctrlavatar::cli {

void add_check_command(CLI::App& app, const GlobalOptions&, Action& action) {
  auto* cmd = app.add_subcommand("check", "validate a subject folder (manifest, scans, poses, split); "
                                          "lists every problem, exit status 1 if any is an error");
  static std::string folder;
  static bool no_scans = false, strict = false;
  cmd->add_option("DATASET", folder, "the subject folder (it holds subject.json)")->required();
  cmd->add_flag("--no-scans", no_scans, "check the manifest and poses only, do not parse the scans");
  cmd->add_flag("--strict", strict, "treat warnings (such as degenerate faces) as errors");
  cmd->callback([&action] {
    action = [] {
      CheckRequest request;
      request.folder = folder;
      request.read_scans = !no_scans;
      request.strict = strict;
      const CheckReport report = check_dataset(request);
      for (const auto& p : report.problems) std::cout << p.text() << '\n';
      std::cout << folder << ": " << report.errors << " error(s), " << report.warnings << " warning(s)\n";
      return report.exit_status();
    };
  });
}

}  // namespace ctrlavatar::cli
