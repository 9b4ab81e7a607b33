// libFuzzer: pose JSON in the SMPL-X layout; problems are reported, nothing throws.
#include <cstddef>
#include <cstdint>
#include <string>

#include "geometry/dataset/subject.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)ctrlavatar::check_pose_json(std::string(reinterpret_cast<const char*>(data), size), "fuzz.json");
  return 0;
}
