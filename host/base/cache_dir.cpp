#include "host/base/cache_dir.hpp"

#include <cstdlib>
#include <string>

namespace ctrlavatar {

std::filesystem::path cache_root() {
  if (const char* xdg = std::getenv("XDG_CACHE_HOME"); xdg && *xdg)
    return std::filesystem::path(xdg) / "ctrlavatar";
  if (const char* home = std::getenv("HOME"); home && *home)
    return std::filesystem::path(home) / ".cache" / "ctrlavatar";
  return {};
}

bool caching_disabled() {
  const char* off = std::getenv("CTRLAVATAR_NO_CACHE");
  return off && *off && std::string(off) != "0";
}

std::filesystem::path cache_directory(std::string_view name) {
  if (caching_disabled()) return {};
  const std::filesystem::path root = cache_root();
  return root.empty() ? root : root / std::string(name);
}

}  // namespace ctrlavatar
