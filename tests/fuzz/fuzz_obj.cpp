// libFuzzer: OBJ text, then (after the first NUL byte) MTL text.
#include <cstddef>
#include <cstdint>
#include <string>

#include "geometry/load_error.hpp"
#include "geometry/obj_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string all(reinterpret_cast<const char*>(data), size);
  const size_t split = all.find('\0');
  const std::string obj = all.substr(0, split);
  const std::string mtl = split == std::string::npos ? std::string() : all.substr(split + 1);
  try {
    const auto mesh = ctrlavatar::geometry::parse_obj(obj, mtl, "fuzz.obj");
    (void)ctrlavatar::geometry::structural_problems(mesh);
  } catch (const ctrlavatar::geometry::LoadError&) {
  }
  return 0;
}
