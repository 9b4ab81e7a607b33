// libFuzzer: .npz archives (libzip underneath); every entry is read.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <string>

#include "geometry/io/load_error.hpp"
#include "geometry/io/npz.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = "/tmp/ctrlavatar-fuzz-" + std::to_string(::getpid()) + ".npz";
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  try {
    ctrlavatar::geometry::NpzArchive npz(path);
    for (const auto& key : npz.keys()) {
      try {
        const auto a = npz.read(key);
        if (!a.is_object()) (void)a.to_doubles();
      } catch (const ctrlavatar::geometry::LoadError&) {
      }
    }
  } catch (const ctrlavatar::geometry::LoadError&) {
  }
  return 0;
}
