#include "host/base/sha256.hpp"

#include <openssl/evp.h>

#include <stdexcept>

namespace ctrlavatar {

Sha256Digest sha256(const void* data, size_t size) {
  Sha256Digest d{};
  unsigned int len = 0;
  if (EVP_Digest(data, size, d.data(), &len, EVP_sha256(), nullptr) != 1 || len != d.size())
    throw std::runtime_error("SHA-256 (OpenSSL EVP_Digest) failed");
  return d;
}

std::string to_hex(const Sha256Digest& d) {
  static const char* digits = "0123456789abcdef";
  std::string s;
  s.reserve(64);
  for (auto b : d) {
    s += digits[b >> 4];
    s += digits[b & 15];
  }
  return s;
}

}  // namespace ctrlavatar
