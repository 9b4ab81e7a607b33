#!/usr/bin/env bash
# Runs every benchmark on the chosen device (CTRLAVATAR_DEVICE or the default) and writes their
# JSON into bench/results/<device-tag>/. Run on a quiet machine: the host references share the cores.
#   bash bench/run_all.sh [DEVICE-TAG]
set -euo pipefail
cd "$(dirname "$0")/.."
tag=${1:-$(./build/ctrlavatar devices | sed -n 's/^selected: \[[0-9]*\] //p' | tr -c 'A-Za-z0-9\n' '-' | cut -c1-40)}
out=bench/results/$tag
mkdir -p "$out"
for b in build/bench/bench_*; do
  name=$(basename "$b")
  echo "== $name"
  "$b" --json "$out/${name#bench_}.json"
done
echo "results in $out"
