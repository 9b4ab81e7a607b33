#pragma once
// Facts about the host machine that results record beside their numbers (docs/performance.md: every
// table names the CPU).
#include <string>

namespace ctrlavatar {

// The "model name" of /proc/cpuinfo (e.g. "AMD EPYC"), or "unknown CPU".
std::string host_cpu_model();

}  // namespace ctrlavatar
