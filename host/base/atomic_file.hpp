#pragma once
// Writing outputs so that nothing is lost: write to a unique temporary name beside the target,
// flush, then rename over it. A crash leaves the previous file (or none), never half a file.
#include <filesystem>
#include <string_view>

namespace ctrlavatar {

// Throws std::runtime_error naming the path when the file cannot be written.
void write_file_atomically(const std::filesystem::path& path, std::string_view bytes);

}  // namespace ctrlavatar
