// libFuzzer: glTF scans (.glb bytes; tinygltf parses, our accessor checks and traversal read).
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <string>

#include "geometry/io/gltf_scan_io.hpp"
#include "geometry/io/load_error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = "/tmp/ctrlavatar-fuzz-" + std::to_string(::getpid()) + ".glb";
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  try {
    const auto mesh = ctrlavatar::geometry::read_gltf_scan(path);
    (void)ctrlavatar::geometry::structural_problems(mesh);
  } catch (const ctrlavatar::geometry::LoadError&) {
  }
  return 0;
}
