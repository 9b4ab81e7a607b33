// `ctrlavatar check DATASET`: validates a subject folder and reports every problem at once.
#include <iostream>

#include "host/cli/commands.hpp"
#include "geometry/dataset/subject.hpp"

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
      CheckOptions options;
      options.read_scans = !no_scans;
      const auto problems = check_subject(folder, options);
      size_t errors = 0, warnings = 0;
      for (const auto& p : problems) {
        std::cout << p.text() << '\n';
        (p.warning ? warnings : errors) += 1;
      }
      std::cout << folder << ": " << errors << " error(s), " << warnings << " warning(s)\n";
      return (errors > 0 || (strict && warnings > 0)) ? 1 : 0;
    };
  });
}

}  // namespace ctrlavatar::cli
