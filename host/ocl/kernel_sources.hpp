#pragma once
// The OpenCL C sources of kernels/, embedded at build time with their #includes expanded.
#include <string>
#include <string_view>
#include <vector>

namespace ctrlavatar::kernels {

struct EmbeddedKernel {
  std::string_view name;    // file name in kernels/, e.g. "ocl_reduce.cl"
  std::string_view source;  // expanded source, with #line directives naming the original files
};

// Every embedded kernel file, sorted by name.
const std::vector<EmbeddedKernel>& embedded_kernels();

// The expanded source of kernels/<name>; throws std::runtime_error listing the known files.
std::string_view source(std::string_view name);

}  // namespace ctrlavatar::kernels
