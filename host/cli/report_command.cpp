// `ctrlavatar report DIR`: DIR/report.md and DIR/report.html from what the demo folder DIR holds,
// each missing part named with the stage that makes it (host/stages/report.hpp). Exit status 1
// when a present file could not be read or an acceptance check failed (the report is written
// either way), so a script sees a bad run.
#include <iostream>

#include "host/cli/commands.hpp"
#include "host/stages/report.hpp"

namespace ctrlavatar::cli {

Run add_report(CLI::App& cmd) {
  auto request = std::make_shared<ReportRequest>();
  cmd.add_option("DIR", request->dir,
                 "the demo folder (subject/, avatar/, eval/, texture/, animation/, export/, timings.json, "
                 "device.json)")
      ->required();
  cmd.add_option(
      "--three", request->three_dir,
      "where three.js is (three.min.js, examples/js/loaders/GLTFLoader.js; default Debian's libjs-three)");
  return [request](const GlobalOptions&) {
    const ReportSummary s = write_report(*request);
    std::cout << "wrote " << s.markdown.string() << " and " << s.html.string() << " (" << s.shown.size()
              << " parts shown, " << s.not_built.size() << " not built"
              << (s.viewer ? ", with the viewer" : "") << ")\n";
    for (const auto& line : s.not_built) std::cout << "  not built: " << line << '\n';
    bool failed = false;
    for (const auto& c : s.checks) {
      std::cout << "  " << (c.pass ? "pass" : "FAIL") << ": " << c.name << " " << c.value << " " << c.relation
                << " " << c.threshold << '\n';
      failed = failed || !c.pass;
    }
    for (const auto& p : s.problems) std::cerr << "unreadable: " << p << '\n';
    return failed || !s.problems.empty() ? 1 : 0;
  };
}

}  // namespace ctrlavatar::cli
