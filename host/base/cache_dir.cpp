#include "host/base/cache_dir.hpp"

#include <cstdlib>

namespace ctrlavatar {

std::filesystem::path cache_root() {
  if (const char* xdg = std::getenv("XDG_CACHE_HOME"); xdg && *xdg) return std::filesystem::path(xdg) / "ctrlavatar";
  if (const char* home = std::getenv("HOME"); home && *home) return std::filesystem::path(home) / ".cache" / "ctrlavatar";
  return {};
}

}  // namespace ctrlavatar
