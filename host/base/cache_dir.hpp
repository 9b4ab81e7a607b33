#pragma once
// Where ctrlavatar keeps what it can rebuild (compiled kernels, training samples, tuning):
// $XDG_CACHE_HOME/ctrlavatar, else $HOME/.cache/ctrlavatar, else empty (no cache location known);
// each cache is a folder below it and decides itself what to do without one.
#include <filesystem>

namespace ctrlavatar {

std::filesystem::path cache_root();

}  // namespace ctrlavatar
