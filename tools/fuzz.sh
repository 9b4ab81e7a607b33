#!/usr/bin/env bash
# Builds the reader fuzzers (clang, libFuzzer, ASan + UBSan, leaks checked) and runs each for
# SECONDS (default 600). New inputs that add coverage are merged into tests/fuzz/corpus/<target>,
# which is kept in the repository. SECONDS=0 only replays the kept corpus (what CI does).
#   bash tools/fuzz.sh [SECONDS] [TARGET ...]     targets: ply obj npy npz pose_json gltf_scan bvh garment_binding
set -euo pipefail
cd "$(dirname "$0")/.."
build=${CTRLAVATAR_FUZZ_BUILD:-build-fuzz}  # where the fuzzers are built
seconds=${1:-600}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(ply obj npy npz pose_json gltf_scan bvh garment_binding)
opt=-O1  # fuzzing runs long: optimise; a replay only runs each input once: compile fast
[ "$seconds" = 0 ] && opt=-O0
cmake -S tests/fuzz -B "$build" -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCTRLAVATAR_FUZZ_OPT="$opt" >/dev/null
cmake --build "$build" -j "$(nproc)" >/dev/null
export ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
# A dictionary per target when tests/fuzz has one (bvh.dict; the JSON readers share json.dict).
dict_of() {
  case $1 in
    bvh) echo tests/fuzz/bvh.dict ;;
    pose_json | garment_binding | gltf_scan) echo tests/fuzz/json.dict ;;
  esac
}
for t in "${targets[@]}"; do
  corpus=tests/fuzz/corpus/$t
  mkdir -p "$corpus"
  dict=$(dict_of "$t")
  dict_arg=()
  [ -n "$dict" ] && [ -f "$dict" ] && dict_arg=(-dict="$dict")
  if [ "$seconds" = 0 ]; then
    echo "fuzz_$t: replaying $(ls "$corpus" | wc -l) corpus inputs"
    "$build"/fuzz_$t -runs=0 -timeout=10 -rss_limit_mb=2048 "$corpus" 2>&1 | tail -n 2
  else
    work=$build/work/$t
    mkdir -p "$work"
    echo "fuzz_$t: fuzzing for ${seconds}s"
    "$build"/fuzz_$t "${dict_arg[@]}" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
      -print_final_stats=1 "$work" "$corpus" 2>&1 | grep -E "^#|stat::|ERROR|SUMMARY" | tail -n 6
    "$build"/fuzz_$t -merge=1 "$corpus" "$work" 2>&1 | grep -E "MERGE-OUTER: [0-9]+ new files" || true
  fi
done
