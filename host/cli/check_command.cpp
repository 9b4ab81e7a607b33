// `ctrlavatar check DATASET`: validates a subject folder and reports every problem at once.
#include <iostream>

#include "host/cli/commands.hpp"
#include "host/stages/check.hpp"

namespace ctrlavatar::cli {

Run add_check(CLI::App& cmd) {
  auto request = std::make_shared<CheckRequest>();
  auto no_scans = std::make_shared<bool>(false);
  cmd.add_option("DATASET", request->folder, "the subject folder (it holds subject.json)")->required();
  cmd.add_flag("--no-scans", *no_scans, "check the manifest and poses only, do not parse the scans");
  cmd.add_flag("--strict", request->strict, "treat warnings (such as degenerate faces) as errors");
  return [request, no_scans](const GlobalOptions&) {
    request->read_scans = !*no_scans;
    const CheckReport report = check_dataset(*request);
    for (const auto& p : report.problems) std::cout << p.text() << '\n';
    std::cout << request->folder.string() << ": " << report.errors << " error(s), " << report.warnings
              << " warning(s)\n";
    return report.exit_status();
  };
}

}  // namespace ctrlavatar::cli
