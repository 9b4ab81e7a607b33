#pragma once
// `ctrlavatar check DATASET` as a library call: every problem of a subject folder (manifest, scans,
// poses, split) at once, counted as errors and warnings, and the exit status the CLI returns.
#include <filesystem>
#include <vector>

#include "geometry/dataset/subject.hpp"

namespace ctrlavatar {

struct CheckRequest {
  std::filesystem::path folder;
  bool read_scans = true;  // false: the manifest and poses only
  bool strict = false;     // warnings (such as degenerate faces) count as errors
};

struct CheckReport {
  std::vector<SubjectProblem> problems;
  size_t errors = 0, warnings = 0;
  int exit_status() const;  // 1 when an error (or, strict, a warning) was found
  bool strict = false;
};

CheckReport check_dataset(const CheckRequest& request);

}  // namespace ctrlavatar
