#pragma once
// Writing outputs so that nothing is lost: write to a temporary name beside the target, flush,
// then rename over it (atomic on POSIX: a reader sees the old file or the new one). A crash leaves
// the previous file (or none), never half a file. The temporary name is unique per process, thread
// and call, so two writers of one path never share it: the last rename wins with a whole file.
#include <filesystem>
#include <functional>
#include <iosfwd>
#include <string_view>

namespace ctrlavatar {

// "<path>.tmp.<pid>.<thread>.<counter>.<random>": never the same twice in this process, nor the
// same as another process's (the pid differs).
std::filesystem::path unique_temporary_path(const std::filesystem::path& path);

// Writes `bytes` (binary-safe). Creates the parent folders. Throws std::runtime_error naming the
// path when the file cannot be written; the temporary file is removed.
void write_file_atomically(const std::filesystem::path& path, std::string_view bytes);

// Lets `write` stream into the temporary file (opened binary); the same guarantees. An exception
// from `write` removes the temporary file and propagates.
void write_file_atomically(const std::filesystem::path& path,
                           const std::function<void(std::ostream&)>& write);

}  // namespace ctrlavatar
