#include "host/ocl/kernel_profile.hpp"

#include <algorithm>
#include <cstdio>
#include <cstdlib>

namespace ctrlavatar::ocl {

namespace {
constexpr size_t kResolveBatch = 4096;  // events held before they are read and released
}

KernelProfile::KernelProfile() {
  const char* env = std::getenv("CTRLAVATAR_PROFILE");
  enabled_ = env && *env && std::string(env) != "0";
}

KernelProfile& KernelProfile::global() {
  static KernelProfile profile;
  return profile;
}

void KernelProfile::push_phase(const std::string& name) {
  phase_lengths_.push_back(phase_.size());
  phase_ += (phase_.empty() ? "" : "/") + name;
}

void KernelProfile::pop_phase() {
  if (phase_lengths_.empty()) return;
  phase_.resize(phase_lengths_.back());
  phase_lengths_.pop_back();
}

void KernelProfile::record(const std::string& kernel, const Event& launch) {
  if (!enabled_ || !launch.valid()) return;
  auto it = std::find_if(rows_.begin(), rows_.end(),
                         [&](const ProfileRow& r) { return r.kernel == kernel && r.phase == phase_; });
  if (it == rows_.end()) {
    rows_.push_back({phase_, kernel, 0, 0.0});
    it = rows_.end() - 1;
  }
  ++it->launches;
  pending_.push_back({size_t(it - rows_.begin()), launch});
  if (pending_.size() >= kResolveBatch) resolve();
}

void KernelProfile::resolve() {
  for (auto& p : pending_) rows_[p.row].ms += p.event.elapsed_ms();
  pending_.clear();
}

std::vector<ProfileRow> KernelProfile::rows(bool clear) {
  resolve();
  std::vector<ProfileRow> out = rows_;
  std::sort(out.begin(), out.end(), [](const ProfileRow& a, const ProfileRow& b) { return a.ms > b.ms; });
  if (clear) rows_.clear();
  return out;
}

ProfilePhase::ProfilePhase(const std::string& name) : active_(KernelProfile::global().enabled()) {
  if (active_) KernelProfile::global().push_phase(name);
}

ProfilePhase::~ProfilePhase() {
  if (active_) KernelProfile::global().pop_phase();
}

std::string format_profile(const std::vector<ProfileRow>& rows) {
  double total = 0;
  size_t phase_width = 5, kernel_width = 6;
  for (const auto& r : rows) {
    total += r.ms;
    phase_width = std::max(phase_width, r.phase.size());
    kernel_width = std::max(kernel_width, r.kernel.size());
  }
  std::string out;
  char line[512];
  std::snprintf(line, sizeof line, "%-*s  %-*s  %9s  %10s  %6s\n", int(phase_width), "phase",
                int(kernel_width), "kernel", "launches", "ms", "%");
  out += line;
  for (const auto& r : rows) {
    std::snprintf(line, sizeof line, "%-*s  %-*s  %9zu  %10.2f  %6.1f\n", int(phase_width), r.phase.c_str(),
                  int(kernel_width), r.kernel.c_str(), r.launches, r.ms,
                  total > 0 ? 100.0 * r.ms / total : 0.0);
    out += line;
  }
  std::snprintf(line, sizeof line, "total device time %.2f ms\n", total);
  out += line;
  return out;
}

}  // namespace ctrlavatar::ocl
