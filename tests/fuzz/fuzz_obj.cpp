// libFuzzer: OBJ text, then (after the first NUL byte) MTL text.
#include <cstddef>
#include <cstdint>
#include <string>

#include "geometry/io/load_error.hpp"
#include "geometry/io/obj_io.hpp"
#include "tests/fuzz/split_at_nul.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto [obj, mtl] = ctrlavatar::fuzz::split_at_nul(data, size);
  try {
    const auto mesh = ctrlavatar::geometry::parse_obj(obj, mtl, "fuzz.obj");
    (void)ctrlavatar::geometry::structural_problems(mesh);
  } catch (const ctrlavatar::geometry::LoadError&) {
  }
  return 0;
}
