#!/usr/bin/env bash
# The main job on the built-in default: install what is missing, build, run.
# Until the avatar pipeline exists (../shared/ROADMAP.md) the demo runs what is built: the device
# check, the built-in body in a pose, and a synthetic clothed subject made from it (the subject the
# training stages will learn from), checked like any dataset. Results land in demo-output/
# (CTRLAVATAR_DEMO_OUT overrides): pictures first.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/install-deps.sh
bash tools/build.sh
out=${CTRLAVATAR_DEMO_OUT:-demo-output}
mkdir -p "$out"
./build/ctrlavatar devices
./build/ctrlavatar smoke
./build/ctrlavatar view builtin --out "$out/builtin-body.png"
./build/ctrlavatar synth --preset demo --seed 1 --overwrite --out "$out/subject"
./build/ctrlavatar check "$out/subject"
echo "demo: pictures in $out/: builtin-body.png (the built-in body), subject/contact_sheet.png (every frame)"
