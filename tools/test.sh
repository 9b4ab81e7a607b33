#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test (CTest; each GoogleTest file is one entry).
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
bash tools/install-deps.sh
bash tools/build.sh
cd build
ctest --output-on-failure -j "$(nproc)" --timeout 900
echo "tools/test.sh: finished in $(( $(date +%s) - start )) s"
