#!/usr/bin/env bash
# The main job on the built-in default: install what is missing, build, run `ctrlavatar demo`, which
# makes the built-in subject, trains the avatar (cpu preset), extracts its canonical mesh and writes
# the report (host/stages/demo.hpp). Results land in demo-output/ (CTRLAVATAR_DEMO_OUT overrides):
# open demo-output/report.html. A second run reuses what the first finished (--force redoes it).
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/install-deps.sh
bash tools/build.sh
out=${CTRLAVATAR_DEMO_OUT:-demo-output}
./build/ctrlavatar devices
./build/ctrlavatar demo --out "$out" "$@"
