#pragma once
// SHA-256 through OpenSSL's EVP interface (libssl-dev): the program-cache key and entry checksum.
#include <array>
#include <cstdint>
#include <string>
#include <string_view>

namespace ctrlavatar {

using Sha256Digest = std::array<std::uint8_t, 32>;

Sha256Digest sha256(const void* data, size_t size);
inline Sha256Digest sha256(std::string_view s) { return sha256(s.data(), s.size()); }
std::string to_hex(const Sha256Digest& d);

}  // namespace ctrlavatar
