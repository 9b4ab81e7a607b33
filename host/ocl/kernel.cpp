#include "host/ocl/kernel.hpp"

#include "host/ocl/cl_error.hpp"
#include "host/ocl/kernel_profile.hpp"

namespace ctrlavatar::ocl {

Kernel::Kernel(const Program& program, const std::string& name) : name_(name), program_name_(program.name()) {
  cl_int err = CL_SUCCESS;
  kernel_ = clCreateKernel(program.get(), name.c_str(), &err);
  if (err == CL_INVALID_KERNEL_NAME) {
    std::string known;
    for (const auto& n : program.kernel_names()) known += " " + n;
    throw Error("clCreateKernel", err,
                "no kernel '" + name + "' in program '" + program.name() + "'; it has:" + known);
  }
  check(err, "clCreateKernel", "kernel '" + name + "' of program '" + program.name() + "'");
  check(clGetKernelInfo(kernel_, CL_KERNEL_NUM_ARGS, sizeof(num_args_), &num_args_, nullptr),
        "clGetKernelInfo", "kernel '" + name + "'");
  arg_set_.assign(num_args_, false);
}

Kernel::Kernel(Kernel&& o) noexcept
    : kernel_(o.kernel_),
      name_(std::move(o.name_)),
      program_name_(std::move(o.program_name_)),
      num_args_(o.num_args_),
      arg_set_(std::move(o.arg_set_)) {
  o.kernel_ = nullptr;
}

Kernel::~Kernel() {
  if (kernel_) clReleaseKernel(kernel_);
}

void Kernel::set_raw(cl_uint index, size_t size, const void* value, const std::string& what) {
  if (index >= num_args_)
    throw Error("kernel '" + name_ + "' has " + std::to_string(num_args_) + " arguments; argument " +
                std::to_string(index) + " does not exist");
  check(clSetKernelArg(kernel_, index, size, value), "clSetKernelArg",
        "kernel '" + name_ + "' argument " + std::to_string(index) + ": " + what);
  arg_set_[index] = true;
}

Event Kernel::launch(Queue& q, NDRange global, NDRange local, const std::vector<Event>& wait) {
  for (cl_uint i = 0; i < num_args_; ++i)
    if (!arg_set_[i])
      throw Error("kernel '" + name_ + "' launched with argument " + std::to_string(i) + " unset");
  if (global.dims == 0) throw Error("kernel '" + name_ + "' launched with an empty global range");
  if (local.dims != 0 && local.dims != global.dims)
    throw Error("kernel '" + name_ + "': local range has " + std::to_string(local.dims) +
                " dimensions, global " + std::to_string(global.dims));
  for (cl_uint d = 0; d < global.dims; ++d) {
    if (global.size[d] == 0) return Event();  // nothing to do
    if (local.dims) global.size[d] = round_up(global.size[d], local.size[d]);
  }
  const auto raw = raw_events(wait);
  Event e;
  check(clEnqueueNDRangeKernel(q.get(), kernel_, global.dims, nullptr, global.size.data(),
                               local.dims ? local.size.data() : nullptr, static_cast<cl_uint>(raw.size()),
                               raw.empty() ? nullptr : raw.data(), e.out()),
        "clEnqueueNDRangeKernel",
        "kernel '" + name_ + "' of '" + program_name_ + "', global " + std::to_string(global.size[0]) +
            (local.dims ? ", local " + std::to_string(local.size[0]) : std::string()));
  if (auto& profile = KernelProfile::global(); profile.enabled()) profile.record(name_, e);
  return e;
}

Event Kernel::launch1d(Queue& q, size_t n, size_t local, const std::vector<Event>& wait) {
  return launch(q, NDRange(n), local ? NDRange(local) : NDRange(), wait);
}

}  // namespace ctrlavatar::ocl
