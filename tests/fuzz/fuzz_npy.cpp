// libFuzzer: the strict .npy parser, and reading every element of what it accepts.
#include <cstddef>
#include <cstdint>

#include "geometry/io/load_error.hpp"
#include "geometry/io/npy.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const auto a = ctrlavatar::geometry::parse_npy(data, size, "fuzz.npy", "fuzz");
    if (!a.is_object()) {
      (void)a.to_doubles();
      a.require_finite();
    }
  } catch (const ctrlavatar::geometry::LoadError&) {
  }
  return 0;
}
