// libFuzzer: a garment binding (JSON) and its OBJ, split at the first NUL byte of the input;
// bad input must come out as a LoadError, nothing else escapes.
#include <cstddef>
#include <cstdint>
#include <string>

#include "geometry/garment_binding_io.hpp"
#include "geometry/load_error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string input(reinterpret_cast<const char*>(data), size);
  const size_t split = input.find('\0');
  const std::string json = input.substr(0, split);
  const std::string obj = split == std::string::npos ? std::string() : input.substr(split + 1);
  try {
    (void)ctrlavatar::geometry::parse_garment_binding(json, "fuzz.binding.json", obj, "fuzz.obj");
  } catch (const ctrlavatar::geometry::LoadError&) {
  }
  return 0;
}
