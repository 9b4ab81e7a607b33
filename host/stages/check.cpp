#include "host/stages/check.hpp"

namespace ctrlavatar {

int CheckReport::exit_status() const { return (errors > 0 || (strict && warnings > 0)) ? 1 : 0; }

CheckReport check_dataset(const CheckRequest& request) {
  CheckOptions options;
  options.read_scans = request.read_scans;
  CheckReport report;
  report.strict = request.strict;
  report.problems = check_subject(request.folder, options);
  for (const auto& p : report.problems) (p.warning ? report.warnings : report.errors) += 1;
  return report;
}

}  // namespace ctrlavatar
