#pragma once
// A kernel of a built program, with checked argument setting and launch helpers.
//
// Launch contract for 1-D kernels: launch1d(q, n, local) rounds the global size up to a multiple
// of `local`; the kernel receives n and returns early for get_global_id(0) >= n (the tail).
#include <CL/cl.h>

#include <array>
#include <string>
#include <type_traits>
#include <vector>

#include "host/ocl/buffer.hpp"
#include "host/ocl/event.hpp"
#include "host/ocl/program.hpp"
#include "host/ocl/queue.hpp"

namespace ctrlavatar::ocl {

// Reserves `bytes` of __local memory for a kernel argument.
struct LocalMemory {
  size_t bytes;
};

struct NDRange {
  NDRange() = default;
  NDRange(size_t x) : dims(1), size{x, 1, 1} {}
  NDRange(size_t x, size_t y) : dims(2), size{x, y, 1} {}
  NDRange(size_t x, size_t y, size_t z) : dims(3), size{x, y, z} {}
  cl_uint dims = 0;  // 0: let the driver choose (local size only)
  std::array<size_t, 3> size{1, 1, 1};
};

inline size_t round_up(size_t n, size_t multiple) {
  return multiple == 0 ? n : (n + multiple - 1) / multiple * multiple;
}

class Kernel {
 public:
  Kernel(const Program& program, const std::string& name);
  Kernel(const Kernel&) = delete;
  Kernel& operator=(const Kernel&) = delete;
  Kernel(Kernel&& o) noexcept;
  Kernel& operator=(Kernel&&) = delete;
  ~Kernel();

  cl_kernel get() const { return kernel_; }
  const std::string& name() const { return name_; }
  cl_uint num_args() const { return num_args_; }

  template <class T>
  void set_arg(cl_uint index, const Buffer<T>& b) {
    cl_mem m = b.get();
    set_raw(index, sizeof(cl_mem), &m, b.describe());
  }
  void set_arg(cl_uint index, const LocalMemory& l) { set_raw(index, l.bytes, nullptr, "local memory"); }
  template <class T, class = std::enable_if_t<std::is_trivially_copyable_v<T>>>
  void set_arg(cl_uint index, const T& value) {
    set_raw(index, sizeof(T), &value, "value of " + std::to_string(sizeof(T)) + " bytes");
  }
  // Sets every argument in order; the count must match the kernel's.
  template <class... Args>
  Kernel& set_args(const Args&... args) {
    if (sizeof...(Args) != num_args_)
      throw Error("kernel '" + name_ + "' takes " + std::to_string(num_args_) + " arguments, " +
                  std::to_string(sizeof...(Args)) + " given");
    cl_uint i = 0;
    (set_arg(i++, args), ...);
    return *this;
  }

  // Enqueues over `global` (each dimension rounded up to a multiple of `local` when given).
  Event launch(Queue& q, NDRange global, NDRange local = {}, const std::vector<Event>& wait = {});
  // 1-D over n items (see the launch contract above).
  Event launch1d(Queue& q, size_t n, size_t local = 64, const std::vector<Event>& wait = {});

 private:
  void set_raw(cl_uint index, size_t size, const void* value, const std::string& what);
  cl_kernel kernel_ = nullptr;
  std::string name_;
  std::string program_name_;
  cl_uint num_args_ = 0;
  std::vector<bool> arg_set_;
};

}  // namespace ctrlavatar::ocl
