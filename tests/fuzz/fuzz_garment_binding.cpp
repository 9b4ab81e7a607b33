// libFuzzer: a garment binding (JSON) and its OBJ, split at the first NUL byte of the input;
// bad input must come out as a LoadError, nothing else escapes.
#include <cstddef>
#include <cstdint>
#include <string>

#include "geometry/synth/garment_binding_io.hpp"
#include "geometry/io/load_error.hpp"
#include "tests/fuzz/split_at_nul.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto [json, obj] = ctrlavatar::fuzz::split_at_nul(data, size);
  try {
    (void)ctrlavatar::geometry::parse_garment_binding(json, "fuzz.binding.json", obj, "fuzz.obj");
  } catch (const ctrlavatar::geometry::LoadError&) {
  }
  return 0;
}
