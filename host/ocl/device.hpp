#pragma once
// OpenCL device discovery and choice.
//
// A device is chosen by a spec: an index into list_devices() ("0"), a device type ("cpu", "gpu",
// "accelerator"), or a case-insensitive substring of the device or platform name ("pthread",
// "NVIDIA"). An empty spec means: $CTRLAVATAR_DEVICE if set, else the first GPU, else the PoCL CPU
// device, else the first device found.
#include <CL/cl.h>

#include <string>
#include <vector>

namespace ctrlavatar::ocl {

struct DeviceInfo {
  int index = -1;  // position in list_devices()
  cl_platform_id platform = nullptr;
  cl_device_id id = nullptr;
  std::string platform_name, platform_version;
  std::string name, vendor, driver_version, device_version, opencl_c_version;
  cl_device_type type = 0;
  cl_uint compute_units = 0;
  cl_uint clock_mhz = 0;
  cl_ulong global_mem_bytes = 0;
  cl_ulong max_alloc_bytes = 0;
  cl_ulong local_mem_bytes = 0;
  bool local_mem_dedicated = false;  // CL_LOCAL: on-chip; CL_GLOBAL: plain cached RAM (PoCL)
  size_t max_work_group_size = 0;
  cl_uint preferred_vector_width_float = 0;
  cl_uint preferred_vector_width_int = 0;
  cl_uint native_vector_width_float = 0;
  bool fp64 = false;
  bool int64_atomics = false;
  std::string extensions;

  bool is_gpu() const { return (type & CL_DEVICE_TYPE_GPU) != 0; }
  bool is_cpu() const { return (type & CL_DEVICE_TYPE_CPU) != 0; }
  bool has_extension(const std::string& ext) const;
  std::string type_name() const;  // "GPU", "CPU", "accelerator", ...
};

// Every device of every platform, in platform order. Empty when no OpenCL platform is installed.
std::vector<DeviceInfo> list_devices();

// Chooses a device by spec (see above); throws ocl::Error listing every device when none matches.
DeviceInfo select_device(const std::string& spec = {});
DeviceInfo select_device(const std::vector<DeviceInfo>& devices, const std::string& spec);

// A multi-line human-readable description of one device (for `ctrlavatar devices`).
std::string describe(const DeviceInfo& d);

}  // namespace ctrlavatar::ocl
