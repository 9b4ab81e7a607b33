#pragma once
// One OpenCL device in use: its context, its in-order profiling queue, and the programs built for
// it. A program (kernel file + options) is built at most once per Context and shared by everyone
// who asks; builds go through the on-disk ProgramCache.
#include <CL/cl.h>

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <utility>

#include "host/ocl/device.hpp"
#include "host/ocl/program.hpp"
#include "host/ocl/queue.hpp"

namespace ctrlavatar::ocl {

class ProgramCache;

class Context {
 public:
  // `cache` defaults to ProgramCache::process_default(); it must outlive the Context.
  explicit Context(DeviceInfo device, ProgramCache* cache = nullptr);
  // Chooses the device by spec (see device.hpp) and creates a Context for it.
  static std::unique_ptr<Context> create(const std::string& device_spec = {});

  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;
  ~Context();

  cl_context get() const { return context_; }
  const DeviceInfo& device() const { return device_; }
  Queue& queue() { return *queue_; }
  ProgramCache& cache() const { return *cache_; }

  // The program of an embedded kernel file (kernels/<file>) with these extra build options,
  // built on first use and shared afterwards. Thread-safe.
  const Program& program(std::string_view kernel_file, const std::string& options = {});
  // The same for a source that is not embedded (generated code, tests), keyed by name + options.
  const Program& program_from_source(const std::string& name, std::string_view source,
                                     const std::string& options = {});
  // How many programs this Context has built or loaded (each at most once).
  size_t programs_loaded() const;

 private:
  DeviceInfo device_;
  ProgramCache* cache_;
  cl_context context_ = nullptr;
  std::unique_ptr<Queue> queue_;
  mutable std::mutex programs_mutex_;
  std::map<std::pair<std::string, std::string>, std::unique_ptr<Program>> programs_;
};

}  // namespace ctrlavatar::ocl
