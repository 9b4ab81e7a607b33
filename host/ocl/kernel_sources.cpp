#include "host/ocl/kernel_sources.hpp"

#include <stdexcept>

namespace ctrlavatar::kernels {

std::string_view source(std::string_view name) {
  for (const auto& k : embedded_kernels())
    if (k.name == name) return k.source;
  std::string known;
  for (const auto& k : embedded_kernels()) known += " " + std::string(k.name);
  throw std::runtime_error("no embedded kernel file '" + std::string(name) + "' (known:" + known + ")");
}

}  // namespace ctrlavatar::kernels
