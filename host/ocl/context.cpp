#include "host/ocl/context.hpp"

#include "host/ocl/cl_error.hpp"
#include "host/ocl/kernel_profile.hpp"
#include "host/ocl/kernel_sources.hpp"
#include "host/ocl/program_cache.hpp"

namespace ctrlavatar::ocl {

Context::Context(DeviceInfo device, ProgramCache* cache)
    : device_(std::move(device)), cache_(cache ? cache : &ProgramCache::process_default()) {
  cl_int err = CL_SUCCESS;
  const cl_context_properties props[] = {CL_CONTEXT_PLATFORM,
                                         reinterpret_cast<cl_context_properties>(device_.platform), 0};
  context_ = clCreateContext(props, 1, &device_.id, nullptr, nullptr, &err);
  check(err, "clCreateContext", "device '" + device_.name + "'");
  queue_ = std::make_unique<Queue>(context_, device_.id);
}

std::unique_ptr<Context> Context::create(const std::string& device_spec) {
  return std::make_unique<Context>(select_device(device_spec));
}

Context::~Context() {
  // The profile's pending events are read while their queue still exists.
  if (auto& profile = KernelProfile::global(); profile.enabled() && queue_) {
    queue_->finish();
    profile.rows();
  }
  queue_.reset();
  programs_.clear();
  if (context_) clReleaseContext(context_);
}

const Program& Context::program(std::string_view kernel_file, const std::string& options) {
  return program_from_source(std::string(kernel_file), kernels::source(kernel_file), options);
}

const Program& Context::program_from_source(const std::string& name, std::string_view source,
                                            const std::string& options) {
  std::lock_guard<std::mutex> lock(programs_mutex_);
  auto key = std::make_pair(name, options);
  auto it = programs_.find(key);
  if (it != programs_.end()) return *it->second;
  auto prog = std::make_unique<Program>(Program::build(*this, name, source, options, *cache_));
  return *programs_.emplace(std::move(key), std::move(prog)).first->second;
}

size_t Context::programs_loaded() const {
  std::lock_guard<std::mutex> lock(programs_mutex_);
  return programs_.size();
}

}  // namespace ctrlavatar::ocl
