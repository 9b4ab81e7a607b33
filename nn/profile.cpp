#include "nn/profile.hpp"

#include <atomic>
#include <mutex>

#include "host/ocl/kernel_profile.hpp"

namespace ctrlavatar::nn::profile {

namespace {
struct Pending {
  ocl::Event event;
  const char* category;
  double flops, bytes;
  std::string phase;
};
std::atomic<bool> g_on{false};
std::mutex g_mutex;
std::vector<Pending> g_pending;
}  // namespace

void enable(bool on) { g_on = on; }
bool enabled() { return g_on; }

void record(ocl::Event event, const char* category, double flops, double bytes) {
  if (!g_on || !event.valid()) return;
  std::lock_guard<std::mutex> lock(g_mutex);
  g_pending.push_back({std::move(event), category, flops, bytes, ocl::KernelProfile::global().phase()});
}

std::vector<Record> take() {
  std::vector<Pending> p;
  {
    std::lock_guard<std::mutex> lock(g_mutex);
    p.swap(g_pending);
  }
  std::vector<Record> out;
  out.reserve(p.size());
  for (const auto& r : p) out.push_back({r.category, r.flops, r.bytes, r.event.elapsed_ms(), r.phase});
  return out;
}

}  // namespace ctrlavatar::nn::profile
