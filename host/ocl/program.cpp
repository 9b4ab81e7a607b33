#include "host/ocl/program.hpp"

#include <chrono>
#include <sstream>

#include "host/ocl/cl_error.hpp"
#include "host/ocl/context.hpp"
#include "host/ocl/program_cache.hpp"

namespace ctrlavatar::ocl {
namespace {

std::string read_build_log(cl_program p, cl_device_id d) {
  size_t size = 0;
  if (clGetProgramBuildInfo(p, d, CL_PROGRAM_BUILD_LOG, 0, nullptr, &size) != CL_SUCCESS)
    return "(no build log)";
  std::string log(size, '\0');
  clGetProgramBuildInfo(p, d, CL_PROGRAM_BUILD_LOG, size, log.data(), nullptr);
  while (!log.empty() && (log.back() == '\0' || log.back() == '\n')) log.pop_back();
  return log;
}

std::vector<unsigned char> program_binary(cl_program p, const std::string& name) {
  size_t size = 0;
  check(clGetProgramInfo(p, CL_PROGRAM_BINARY_SIZES, sizeof(size), &size, nullptr), "clGetProgramInfo",
        "CL_PROGRAM_BINARY_SIZES of " + name);
  std::vector<unsigned char> bin(size);
  unsigned char* ptr = bin.data();
  if (size > 0)
    check(clGetProgramInfo(p, CL_PROGRAM_BINARIES, sizeof(ptr), &ptr, nullptr), "clGetProgramInfo",
          "CL_PROGRAM_BINARIES of " + name);
  return bin;
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

std::string Program::base_options(const Context& ctx) {
  std::string o = "-cl-std=CL1.2";
  o += ctx.device().is_gpu() ? " -DCTRLAVATAR_GPU=1" : " -DCTRLAVATAR_CPU=1";
  return o;
}

Program Program::build(const Context& ctx, std::string name, std::string_view source,
                       const std::string& options, ProgramCache& cache) {
  const auto t0 = std::chrono::steady_clock::now();
  Program prog;
  prog.name_ = std::move(name);
  prog.options_ = base_options(ctx) + (options.empty() ? "" : " " + options);
  cl_device_id dev = ctx.device().id;

  const std::string key =
      cache.enabled() ? ProgramCache::key(ctx.device(), source, prog.options_) : std::string();
  if (cache.enabled()) {
    if (auto bin = cache.load(key)) {
      const unsigned char* ptr = bin->data();
      size_t size = bin->size();
      cl_int status = CL_SUCCESS, err = CL_SUCCESS;
      cl_program p = clCreateProgramWithBinary(ctx.get(), 1, &dev, &size, &ptr, &status, &err);
      if (err == CL_SUCCESS && status == CL_SUCCESS &&
          clBuildProgram(p, 1, &dev, prog.options_.c_str(), nullptr, nullptr) == CL_SUCCESS) {
        prog.program_ = p;
        prog.origin_ = ProgramOrigin::DiskCache;
        prog.build_ms_ = ms_since(t0);
        return prog;
      }
      if (p) clReleaseProgram(p);
      cache.report_rejected(key);  // a binary the driver no longer takes: rebuild below
    }
  }

  const char* src = source.data();
  const size_t len = source.size();
  cl_int err = CL_SUCCESS;
  cl_program p = clCreateProgramWithSource(ctx.get(), 1, &src, &len, &err);
  check(err, "clCreateProgramWithSource", "program '" + prog.name_ + "'");
  err = clBuildProgram(p, 1, &dev, prog.options_.c_str(), nullptr, nullptr);
  std::string log = read_build_log(p, dev);
  if (err != CL_SUCCESS) {
    clReleaseProgram(p);
    throw BuildError(err, prog.name_, prog.options_, log);
  }
  prog.program_ = p;
  prog.log_ = std::move(log);
  prog.origin_ = ProgramOrigin::Compiled;
  if (cache.enabled()) cache.store(key, program_binary(p, prog.name_));
  prog.build_ms_ = ms_since(t0);
  return prog;
}

Program::Program(Program&& o) noexcept
    : program_(o.program_),
      name_(std::move(o.name_)),
      options_(std::move(o.options_)),
      log_(std::move(o.log_)),
      origin_(o.origin_),
      build_ms_(o.build_ms_) {
  o.program_ = nullptr;
}

Program& Program::operator=(Program&& o) noexcept {
  if (this != &o) {
    if (program_) clReleaseProgram(program_);
    program_ = o.program_;
    o.program_ = nullptr;
    name_ = std::move(o.name_);
    options_ = std::move(o.options_);
    log_ = std::move(o.log_);
    origin_ = o.origin_;
    build_ms_ = o.build_ms_;
  }
  return *this;
}

Program::~Program() {
  if (program_) clReleaseProgram(program_);
}

std::vector<std::string> Program::kernel_names() const {
  size_t size = 0;
  check(clGetProgramInfo(program_, CL_PROGRAM_KERNEL_NAMES, 0, nullptr, &size), "clGetProgramInfo",
        "CL_PROGRAM_KERNEL_NAMES of " + name_);
  std::string all(size, '\0');
  check(clGetProgramInfo(program_, CL_PROGRAM_KERNEL_NAMES, size, all.data(), nullptr), "clGetProgramInfo",
        "CL_PROGRAM_KERNEL_NAMES of " + name_);
  std::vector<std::string> names;
  std::istringstream in(all.c_str());
  std::string n;
  while (std::getline(in, n, ';'))
    if (!n.empty()) names.push_back(n);
  return names;
}

}  // namespace ctrlavatar::ocl
