#pragma once
// A built OpenCL program. Build from source through the program cache: a cache hit skips the
// compiler, a miss compiles and stores the device binary. A failed build throws BuildError with
// the compiler's full log.
#include <CL/cl.h>

#include <string>
#include <string_view>
#include <vector>

namespace ctrlavatar::ocl {

class Context;
class ProgramCache;

enum class ProgramOrigin { Compiled, DiskCache };

class Program {
 public:
  // Options every program gets: OpenCL C 1.2 (what PoCL and most GPU drivers offer), no fast math
  // (the gradient checks need IEEE float), and a define naming the device type for tuning.
  static std::string base_options(const Context& ctx);

  // `name` identifies the program in messages (the kernel file, e.g. "ocl_reduce.cl").
  static Program build(const Context& ctx, std::string name, std::string_view source,
                       const std::string& options, ProgramCache& cache);

  Program(const Program&) = delete;
  Program& operator=(const Program&) = delete;
  Program(Program&& o) noexcept;
  Program& operator=(Program&& o) noexcept;
  ~Program();

  cl_program get() const { return program_; }
  const std::string& name() const { return name_; }
  const std::string& options() const { return options_; }  // full options, base included
  ProgramOrigin origin() const { return origin_; }
  double build_ms() const { return build_ms_; }          // wall time of this build or cache load
  const std::string& build_log() const { return log_; }  // warnings of a successful compile
  std::vector<std::string> kernel_names() const;

 private:
  Program() = default;
  cl_program program_ = nullptr;
  std::string name_, options_, log_;
  ProgramOrigin origin_ = ProgramOrigin::Compiled;
  double build_ms_ = 0;
};

}  // namespace ctrlavatar::ocl
