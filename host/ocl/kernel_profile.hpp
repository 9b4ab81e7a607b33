#pragma once
// An opt-in account of where device time goes: every kernel launch's device time (from the queue's
// profiling events), grouped by the phase the host code is in and the kernel's name. Host code
// names its phases with ProfilePhase scopes; they nest, and a launch is booked to the path of the
// open scopes ("occupancy path/broyden"). Off by default (a launch then costs one branch); on when
// the environment sets CTRLAVATAR_PROFILE or after enable(true). Launch overhead and transfers are
// not kernels: a caller that times a phase on the host sees them as the gap to the device time.
#include <cstddef>
#include <string>
#include <vector>

#include "host/ocl/event.hpp"

namespace ctrlavatar::ocl {

struct ProfileRow {
  std::string phase;   // "/"-joined open scopes at launch ("" outside any)
  std::string kernel;  // the kernel's name
  size_t launches = 0;
  double ms = 0;  // summed device time (CL_PROFILING_COMMAND_START to _END)
};

class KernelProfile {
 public:
  static KernelProfile& global();
  bool enabled() const { return enabled_; }
  void enable(bool on) { enabled_ = on; }
  // Keeps the launch's event until it is resolved (in batches, so memory stays bounded).
  void record(const std::string& kernel, const Event& launch);
  // Resolves what is pending (waits for it), returns the rows summed so far (largest first), and
  // with `clear` starts a new account.
  std::vector<ProfileRow> rows(bool clear = false);
  void clear() { rows(true); }

  // The open scopes (ProfilePhase keeps them).
  void push_phase(const std::string& name);
  void pop_phase();
  const std::string& phase() const { return phase_; }

 private:
  KernelProfile();
  void resolve();
  struct Pending {
    size_t row;
    Event event;
  };
  bool enabled_ = false;
  std::string phase_;
  std::vector<size_t> phase_lengths_;
  std::vector<ProfileRow> rows_;
  std::vector<Pending> pending_;
};

// Books the launches of its lifetime to `name` (inside the phases already open).
class ProfilePhase {
 public:
  explicit ProfilePhase(const std::string& name);
  ~ProfilePhase();
  ProfilePhase(const ProfilePhase&) = delete;
  ProfilePhase& operator=(const ProfilePhase&) = delete;

 private:
  bool active_;
};

// The rows as an aligned text table: phase, kernel, launches, ms, percent of the total.
std::string format_profile(const std::vector<ProfileRow>& rows);

}  // namespace ctrlavatar::ocl
