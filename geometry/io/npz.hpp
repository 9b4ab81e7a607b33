#pragma once
// NumPy .npz archives: a zip (stored or deflated entries) of .npy files, one per key. Entries are
// decompressed and parsed when asked for, so keys a loader does not need (the pickled joint2num
// and part2num of real SMPL-X files, landmark tables) cost nothing and cannot fail the load.
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "geometry/io/npy.hpp"

namespace ctrlavatar::geometry {

class NpzArchive {
 public:
  // Opens the archive and lists its entries; throws LoadError if it is not a readable zip.
  explicit NpzArchive(const std::filesystem::path& path);
  ~NpzArchive();
  NpzArchive(const NpzArchive&) = delete;
  NpzArchive& operator=(const NpzArchive&) = delete;

  const std::string& path() const { return path_; }
  // The keys, i.e. entry names without the ".npy" suffix, in archive order.
  const std::vector<std::string>& keys() const { return keys_; }
  bool has(const std::string& key) const;
  // Decompresses and parses one entry; throws LoadError naming the key if it is missing or bad.
  NpyArray read(const std::string& key) const;

 private:
  struct Handle;
  std::string path_;
  std::unique_ptr<Handle> zip_;
  std::vector<std::string> keys_;
};

}  // namespace ctrlavatar::geometry
