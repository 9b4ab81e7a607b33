#include "host/ocl/device.hpp"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <iomanip>
#include <sstream>

#include "host/ocl/cl_error.hpp"

namespace ctrlavatar::ocl {
namespace {

std::string platform_string(cl_platform_id p, cl_platform_info what) {
  size_t size = 0;
  check(clGetPlatformInfo(p, what, 0, nullptr, &size), "clGetPlatformInfo");
  std::string s(size, '\0');
  check(clGetPlatformInfo(p, what, size, s.data(), nullptr), "clGetPlatformInfo");
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

std::string device_string(cl_device_id d, cl_device_info what) {
  size_t size = 0;
  check(clGetDeviceInfo(d, what, 0, nullptr, &size), "clGetDeviceInfo");
  std::string s(size, '\0');
  check(clGetDeviceInfo(d, what, size, s.data(), nullptr), "clGetDeviceInfo");
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

template <class T>
T device_value(cl_device_id d, cl_device_info what) {
  T v{};
  check(clGetDeviceInfo(d, what, sizeof(T), &v, nullptr), "clGetDeviceInfo");
  return v;
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

bool is_index(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c); });
}

std::string device_list_text(const std::vector<DeviceInfo>& devices) {
  if (devices.empty()) return "no OpenCL device is installed (on Debian: apt-get install pocl-opencl-icd)";
  std::string s = "available devices:";
  for (const auto& d : devices)
    s += "\n  [" + std::to_string(d.index) + "] " + d.type_name() + "  " + d.name + "  (" + d.platform_name +
         ")";
  return s;
}

}  // namespace

bool DeviceInfo::has_extension(const std::string& ext) const {
  std::istringstream in(extensions);
  std::string e;
  while (in >> e)
    if (e == ext) return true;
  return false;
}

std::string DeviceInfo::type_name() const {
  if (type & CL_DEVICE_TYPE_GPU) return "GPU";
  if (type & CL_DEVICE_TYPE_CPU) return "CPU";
  if (type & CL_DEVICE_TYPE_ACCELERATOR) return "accelerator";
  return "other";
}

std::vector<DeviceInfo> list_devices() {
  cl_uint n_platforms = 0;
  cl_int err = clGetPlatformIDs(0, nullptr, &n_platforms);
  if (err == -1001 /* CL_PLATFORM_NOT_FOUND_KHR: the ICD loader found no driver */ || n_platforms == 0)
    return {};
  check(err, "clGetPlatformIDs");
  std::vector<cl_platform_id> platforms(n_platforms);
  check(clGetPlatformIDs(n_platforms, platforms.data(), nullptr), "clGetPlatformIDs");

  std::vector<DeviceInfo> out;
  for (cl_platform_id p : platforms) {
    cl_uint n = 0;
    err = clGetDeviceIDs(p, CL_DEVICE_TYPE_ALL, 0, nullptr, &n);
    if (err == CL_DEVICE_NOT_FOUND || n == 0) continue;
    check(err, "clGetDeviceIDs");
    std::vector<cl_device_id> ids(n);
    check(clGetDeviceIDs(p, CL_DEVICE_TYPE_ALL, n, ids.data(), nullptr), "clGetDeviceIDs");
    for (cl_device_id id : ids) {
      DeviceInfo d;
      d.index = static_cast<int>(out.size());
      d.platform = p;
      d.id = id;
      d.platform_name = platform_string(p, CL_PLATFORM_NAME);
      d.platform_version = platform_string(p, CL_PLATFORM_VERSION);
      d.name = device_string(id, CL_DEVICE_NAME);
      d.vendor = device_string(id, CL_DEVICE_VENDOR);
      d.driver_version = device_string(id, CL_DRIVER_VERSION);
      d.device_version = device_string(id, CL_DEVICE_VERSION);
      d.opencl_c_version = device_string(id, CL_DEVICE_OPENCL_C_VERSION);
      d.extensions = device_string(id, CL_DEVICE_EXTENSIONS);
      d.type = device_value<cl_device_type>(id, CL_DEVICE_TYPE);
      d.compute_units = device_value<cl_uint>(id, CL_DEVICE_MAX_COMPUTE_UNITS);
      d.clock_mhz = device_value<cl_uint>(id, CL_DEVICE_MAX_CLOCK_FREQUENCY);
      d.global_mem_bytes = device_value<cl_ulong>(id, CL_DEVICE_GLOBAL_MEM_SIZE);
      d.max_alloc_bytes = device_value<cl_ulong>(id, CL_DEVICE_MAX_MEM_ALLOC_SIZE);
      d.local_mem_bytes = device_value<cl_ulong>(id, CL_DEVICE_LOCAL_MEM_SIZE);
      d.local_mem_dedicated =
          device_value<cl_device_local_mem_type>(id, CL_DEVICE_LOCAL_MEM_TYPE) == CL_LOCAL;
      d.max_work_group_size = device_value<size_t>(id, CL_DEVICE_MAX_WORK_GROUP_SIZE);
      d.preferred_vector_width_float = device_value<cl_uint>(id, CL_DEVICE_PREFERRED_VECTOR_WIDTH_FLOAT);
      d.preferred_vector_width_int = device_value<cl_uint>(id, CL_DEVICE_PREFERRED_VECTOR_WIDTH_INT);
      d.native_vector_width_float = device_value<cl_uint>(id, CL_DEVICE_NATIVE_VECTOR_WIDTH_FLOAT);
      d.fp64 = device_value<cl_device_fp_config>(id, CL_DEVICE_DOUBLE_FP_CONFIG) != 0;
      d.int64_atomics = d.has_extension("cl_khr_int64_base_atomics");
      out.push_back(std::move(d));
    }
  }
  return out;
}

DeviceInfo select_device(const std::vector<DeviceInfo>& devices, const std::string& spec_in) {
  std::string spec = spec_in;
  std::string source = "--device";
  if (spec.empty()) {
    if (const char* env = std::getenv("CTRLAVATAR_DEVICE"); env && *env) {
      spec = env;
      source = "CTRLAVATAR_DEVICE";
    }
  }
  if (devices.empty()) throw Error("device selection: " + device_list_text(devices));

  if (spec.empty()) {
    for (const auto& d : devices)
      if (d.is_gpu()) return d;
    for (const auto& d : devices)
      if (d.is_cpu() && lower(d.platform_name).find("portable computing language") != std::string::npos)
        return d;
    return devices.front();
  }

  const std::string want = lower(spec);
  if (is_index(spec)) {
    const unsigned long i = std::stoul(spec);
    if (i < devices.size()) return devices[i];
    throw Error(source + " " + spec + ": there is no device with that index; " + device_list_text(devices));
  }
  cl_device_type type = 0;
  if (want == "gpu") type = CL_DEVICE_TYPE_GPU;
  if (want == "cpu") type = CL_DEVICE_TYPE_CPU;
  if (want == "accelerator") type = CL_DEVICE_TYPE_ACCELERATOR;
  if (type != 0) {
    for (const auto& d : devices)
      if (d.type & type) return d;
    throw Error(source + " " + spec + ": no device of that type; " + device_list_text(devices));
  }
  for (const auto& d : devices)
    if (lower(d.name).find(want) != std::string::npos) return d;
  for (const auto& d : devices)
    if (lower(d.platform_name).find(want) != std::string::npos) return d;
  throw Error(source + " '" + spec + "' matches no device index, type (cpu/gpu/accelerator) or name; " +
              device_list_text(devices));
}

DeviceInfo select_device(const std::string& spec) { return select_device(list_devices(), spec); }

std::string describe(const DeviceInfo& d) {
  auto mib = [](cl_ulong b) {
    std::ostringstream s;
    s << std::fixed << std::setprecision(b >= (1ull << 30) ? 2 : 0)
      << (b >= (1ull << 30) ? b / double(1ull << 30) : b / double(1ull << 20))
      << (b >= (1ull << 30) ? " GiB" : " MiB");
    if (b < (1ull << 20)) {
      s.str("");
      s << b / 1024 << " KiB";
    }
    return s.str();
  };
  std::ostringstream s;
  s << "[" << d.index << "] " << d.name << "\n"
    << "    platform          " << d.platform_name << " (" << d.platform_version << ")\n"
    << "    type              " << d.type_name() << ", vendor " << d.vendor << "\n"
    << "    driver            " << d.driver_version << ", " << d.device_version << "\n"
    << "    OpenCL C          " << d.opencl_c_version << "\n"
    << "    compute units     " << d.compute_units << " at " << d.clock_mhz << " MHz\n"
    << "    global memory     " << mib(d.global_mem_bytes) << " (max allocation " << mib(d.max_alloc_bytes)
    << ")\n"
    << "    local memory      " << mib(d.local_mem_bytes) << ", "
    << (d.local_mem_dedicated ? "dedicated (on-chip)" : "global (cached RAM)") << "\n"
    << "    max work-group    " << d.max_work_group_size << "\n"
    << "    vector width      float preferred " << d.preferred_vector_width_float << " / native "
    << d.native_vector_width_float << ", int preferred " << d.preferred_vector_width_int << "\n"
    << "    fp64              " << (d.fp64 ? "yes" : "no") << "\n"
    << "    int64 atomics     " << (d.int64_atomics ? "yes" : "no") << "\n"
    << "    float atomics     "
    << (d.has_extension("cl_ext_float_atomics") ? "yes (cl_ext_float_atomics)" : "no (reductions are trees)")
    << "\n";
  return s.str();
}

}  // namespace ctrlavatar::ocl
