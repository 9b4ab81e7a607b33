#include "host/ocl/program_cache.hpp"

#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

#include "host/base/atomic_file.hpp"
#include "host/base/cache_dir.hpp"
#include "host/base/sha256.hpp"

namespace ctrlavatar::ocl {
namespace {

constexpr char kMagic[8] = {'C', 'A', 'V', 'P', 'R', 'O', 'G', '\n'};
constexpr std::uint32_t kFormatVersion = 1;

struct EntryHeader {
  char magic[8];
  std::uint32_t version;
  std::uint32_t reserved;
  std::uint64_t payload_bytes;
  std::uint8_t payload_sha256[32];
};
static_assert(sizeof(EntryHeader) == 56, "cache entry header must have a fixed layout");

}  // namespace

ProgramCache::ProgramCache(std::filesystem::path directory) : directory_(std::move(directory)) {}

std::filesystem::path ProgramCache::default_directory() {
  return caching_disabled() ? std::filesystem::path()
                            : cache_root();  // host/base/cache_dir.hpp: the one rule
}

ProgramCache& ProgramCache::process_default() {
  static ProgramCache cache(default_directory());
  return cache;
}

std::string ProgramCache::key(const DeviceInfo& device, std::string_view source, std::string_view options) {
  // Length-prefixed fields, so no two different tuples hash the same text.
  std::ostringstream s;
  auto field = [&s](std::string_view v) { s << v.size() << ':' << v << '\n'; };
  field("ctrlavatar-program-cache-v1");
  field(source);
  field(options);
  field(device.name);
  field(device.driver_version);
  field(device.device_version);
  field(device.platform_name);
  field(device.platform_version);
  return to_hex(sha256(s.str()));
}

std::filesystem::path ProgramCache::entry_path(const std::string& key) const {
  return directory_ / (key + ".clbin");
}

std::optional<std::vector<unsigned char>> ProgramCache::load(const std::string& key) {
  if (!enabled()) return std::nullopt;
  const auto path = entry_path(key);
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    ++misses_;
    return std::nullopt;
  }
  auto reject = [&]() -> std::optional<std::vector<unsigned char>> {
    ++corrupt_;
    in.close();
    std::error_code ec;
    std::filesystem::remove(path, ec);
    return std::nullopt;
  };
  EntryHeader h{};
  if (!in.read(reinterpret_cast<char*>(&h), sizeof(h))) return reject();
  if (std::memcmp(h.magic, kMagic, sizeof(kMagic)) != 0 || h.version != kFormatVersion) return reject();
  if (h.payload_bytes == 0 || h.payload_bytes > (1ull << 32)) return reject();
  std::vector<unsigned char> payload(h.payload_bytes);
  if (!in.read(reinterpret_cast<char*>(payload.data()), static_cast<std::streamsize>(payload.size())))
    return reject();
  if (in.peek() != std::char_traits<char>::eof()) return reject();  // trailing bytes: not what we wrote
  const auto digest = sha256(payload.data(), payload.size());
  if (std::memcmp(digest.data(), h.payload_sha256, digest.size()) != 0) return reject();
  ++hits_;
  return payload;
}

void ProgramCache::store(const std::string& key, const std::vector<unsigned char>& binary) {
  if (!enabled() || binary.empty()) return;
  std::error_code ec;
  std::filesystem::create_directories(directory_, ec);
  if (ec) return;
  EntryHeader h{};
  std::memcpy(h.magic, kMagic, sizeof(kMagic));
  h.version = kFormatVersion;
  h.payload_bytes = binary.size();
  const auto digest = sha256(binary.data(), binary.size());
  std::memcpy(h.payload_sha256, digest.data(), digest.size());

  // A failed store is not an error: the program was built, only the next process rebuilds it.
  try {
    write_file_atomically(entry_path(key), [&](std::ostream& out) {
      out.write(reinterpret_cast<const char*>(&h), sizeof(h));
      out.write(reinterpret_cast<const char*>(binary.data()), static_cast<std::streamsize>(binary.size()));
    });
  } catch (const std::exception&) {
    return;
  }
  ++stores_;
}

void ProgramCache::report_rejected(const std::string& key) {
  ++corrupt_;
  --hits_;  // load() counted it as a hit
  std::error_code ec;
  std::filesystem::remove(entry_path(key), ec);
}

ProgramCacheStats ProgramCache::stats() const {
  return {hits_.load(), misses_.load(), corrupt_.load(), stores_.load()};
}

}  // namespace ctrlavatar::ocl
