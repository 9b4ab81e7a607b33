#pragma once
// Where ctrlavatar keeps what it can rebuild (compiled kernels, training samples, tuning):
// $XDG_CACHE_HOME/ctrlavatar, else $HOME/.cache/ctrlavatar, else empty (no cache location known);
// each cache is a folder below it and decides itself what to do without one.
// One switch turns every cache off: CTRLAVATAR_NO_CACHE set to anything but "" or "0" (the CLI's
// --no-cache sets it). Then cache_directory() is empty and no cache reads or writes.
#include <filesystem>
#include <string_view>

namespace ctrlavatar {

std::filesystem::path cache_root();

// True when CTRLAVATAR_NO_CACHE asks for no cache.
bool caching_disabled();

// cache_root() / name, or empty when caching is disabled or no root is known.
std::filesystem::path cache_directory(std::string_view name);

}  // namespace ctrlavatar
