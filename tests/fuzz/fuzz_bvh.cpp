// libFuzzer: BVH motion capture (the hierarchy, channels and frames), then its forward kinematics.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <string>

#include "geometry/body/bvh.hpp"
#include "geometry/io/load_error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = "/tmp/ctrlavatar-fuzz-" + std::to_string(::getpid()) + ".bvh";
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  try {
    const auto motion = ctrlavatar::geometry::read_bvh(path);
    if (motion.frame_count > 0) (void)motion.world_matrices(motion.frame_count - 1);
  } catch (const ctrlavatar::geometry::LoadError&) {
  }
  return 0;
}
