// `ctrlavatar devices`: every OpenCL platform and device, and which one would be used.
#include <iostream>

#include "host/cli/commands.hpp"
#include "host/ocl/device.hpp"

namespace ctrlavatar::cli {

Run add_devices(CLI::App&) {
  return [](const GlobalOptions& g) {
    const auto devices = ocl::list_devices();
    if (devices.empty()) {
      std::cout << "No OpenCL device found. On Debian 12: apt-get install pocl-opencl-icd\n";
      return 1;
    }
    for (const auto& d : devices) std::cout << ocl::describe(d) << '\n';
    const auto chosen = ocl::select_device(devices, g.device);
    std::cout << "selected: [" << chosen.index << "] " << chosen.name << '\n';
    return 0;
  };
}

}  // namespace ctrlavatar::cli
