#!/usr/bin/env bash
# Configures and builds ctrlavatar (Release) into ./build. Extra arguments go to CMake.
set -euo pipefail
cd "$(dirname "$0")/.."
generator=()
if command -v ninja >/dev/null 2>&1; then generator=(-G Ninja); fi
if [ -f build/CMakeCache.txt ]; then generator=(); fi  # keep the generator an existing build chose
cmake -S . -B build "${generator[@]}" -DCMAKE_BUILD_TYPE=Release -DCTRLAVATAR_WERROR=ON "$@"
cmake --build build -j "$(nproc)"
