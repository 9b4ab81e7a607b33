#pragma once
// Per-kernel device times of nn/'s launches (bench_nn --profile, docs/performance.md ## nn): while
// enabled, every nn launch hands its event to record() with a category ("gemm forward", "softplus
// backward", ...) and the FLOPs and bytes it moves by the bench convention; take() waits for
// them and returns device time per record. Off by default: then record() drops the event and
// costs one atomic load, so the training path pays nothing.
#include <string>
#include <vector>

#include "host/ocl/event.hpp"

namespace ctrlavatar::nn::profile {

struct Record {
  std::string category;  // what kind of work (one row of the profile table)
  double flops = 0, bytes = 0;
  double ms = 0;      // device time, CL_PROFILING_COMMAND_START → END
  std::string phase;  // the open ocl::ProfilePhase scopes at launch (host/ocl/kernel_profile.hpp)
};

void enable(bool on);
bool enabled();
void record(ocl::Event event, const char* category, double flops, double bytes);
// The records since the last take(), in launch order (waits for their events).
std::vector<Record> take();

}  // namespace ctrlavatar::nn::profile
