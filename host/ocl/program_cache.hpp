#pragma once
// The on-disk cache of compiled OpenCL programs.
//
// Key: SHA-256 of (expanded source, build options, device name, driver version, platform name and
// version). Location: $XDG_CACHE_HOME/ctrlavatar, else ~/.cache/ctrlavatar; CTRLAVATAR_NO_CACHE=1
// turns it off. An entry is a small header (magic, format version, payload size, SHA-256 of the
// payload) followed by the device binary; it is written to a unique temporary name and renamed,
// so concurrent processes never read a half-written entry. A truncated or corrupted entry fails its
// checksum, is counted, and the program is rebuilt from source and stored again.
#include <atomic>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "host/ocl/device.hpp"

namespace ctrlavatar::ocl {

struct ProgramCacheStats {
  size_t hits = 0;     // a valid entry was found
  size_t misses = 0;   // no entry
  size_t corrupt = 0;  // an entry failed its checks (or the driver rejected the binary)
  size_t stores = 0;   // entries written
};

class ProgramCache {
 public:
  // A cache in `directory`; an empty path gives a disabled cache.
  explicit ProgramCache(std::filesystem::path directory);

  // The cache every Context uses unless told otherwise, configured from the environment.
  static ProgramCache& process_default();
  // $XDG_CACHE_HOME/ctrlavatar, else $HOME/.cache/ctrlavatar; empty when CTRLAVATAR_NO_CACHE=1.
  static std::filesystem::path default_directory();

  bool enabled() const { return !directory_.empty(); }
  const std::filesystem::path& directory() const { return directory_; }

  static std::string key(const DeviceInfo& device, std::string_view source, std::string_view options);
  std::filesystem::path entry_path(const std::string& key) const;

  // The stored binary, or nothing on a miss or a corrupt entry (which is removed).
  std::optional<std::vector<unsigned char>> load(const std::string& key);
  // Stores atomically; a failure to write (read-only disk, full disk) is not an error for the caller.
  void store(const std::string& key, const std::vector<unsigned char>& binary);
  // Called when the driver rejects a binary that passed the checksum (e.g. after a driver change).
  void report_rejected(const std::string& key);

  ProgramCacheStats stats() const;

 private:
  std::filesystem::path directory_;
  std::atomic<size_t> hits_{0}, misses_{0}, corrupt_{0}, stores_{0};
};

}  // namespace ctrlavatar::ocl
