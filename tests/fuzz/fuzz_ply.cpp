// libFuzzer: the PLY parser must reject bad bytes with LoadError, never crash, hang or leak.
#include <cstddef>
#include <cstdint>

#include "geometry/io/load_error.hpp"
#include "geometry/io/ply_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const auto mesh = ctrlavatar::geometry::parse_ply(data, size, "fuzz.ply");
    (void)ctrlavatar::geometry::structural_problems(mesh);
    (void)ctrlavatar::geometry::degenerate_triangles(mesh);
  } catch (const ctrlavatar::geometry::LoadError&) {
  }
  return 0;
}
