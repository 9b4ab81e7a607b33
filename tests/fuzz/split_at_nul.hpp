#pragma once
// Fuzz inputs that carry two files (a reader that takes a companion file: OBJ + MTL, binding
// JSON + OBJ): the bytes before the first NUL are the first file, the rest the second (empty
// without a NUL).
#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>

namespace ctrlavatar::fuzz {

inline std::pair<std::string, std::string> split_at_nul(const uint8_t* data, size_t size) {
  const std::string all(reinterpret_cast<const char*>(data), size);
  const size_t split = all.find('\0');
  return {all.substr(0, split), split == std::string::npos ? std::string() : all.substr(split + 1)};
}

}  // namespace ctrlavatar::fuzz
