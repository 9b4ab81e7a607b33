#!/usr/bin/env bash
# The main job on the built-in default: install what is missing, build, run.
# Until the avatar pipeline exists this lists the OpenCL devices and runs the kernel smoke check
# on the default device; it grows into the full demo (see ../shared/ROADMAP.md).
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/install-deps.sh
bash tools/build.sh
./build/ctrlavatar devices
./build/ctrlavatar smoke
