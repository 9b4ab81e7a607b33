#!/usr/bin/env bash
# The GPU check, in two halves, because the GPU machine that is sometimes lent has NVIDIA's driver
# and PyTorch but no Debian packages and no network.
#
#   bash tools/device-check.sh pack [PACK]   here: build (Release, benches for x86-64-v3), and put the
#                                            executables, the shared libraries they load (from ldd,
#                                            without the C library; OpenImageIO's plugin-only ones as
#                                            stubs) and the OpenCL ICD loader into PACK (default
#                                            build-pack/, git-ignored): one xz archive, under 64 MiB
#   bash tools/device-check.sh run [PACK] [OUT]  there: find NVIDIA's OpenCL library, point an ICD
#                                            file at it (OCL_ICD_VENDORS), then run `ctrlavatar
#                                            devices`, the tests, the benchmarks (PyTorch on the GPU
#                                            as the MLP peer) and the demo, each section time-capped,
#                                            writing OUT/device-check.json and OUT/*.log as it goes
#                                            (OUT defaults to $OUT, else device-check-out/). Under
#                                            5 minutes in all; without NVIDIA's OpenCL library it
#                                            says so and stops within seconds (exit status 3);
#                                            exit status 1 when the devices, a test or the demo failed.
#
# Through the device tool of these sessions: run(command='bash tools/device-check.sh run build-pack
# "$OUT"', carry=["build-pack"], timeout_s=330): build-pack is git-ignored, so it must be carried.
#
# Rehearsal on a machine without NVIDIA (the run half end to end on PoCL, on a few tests):
#   CTRLAVATAR_NVIDIA_LIB_DIRS=DIR (a folder with libnvidia-opencl.so.1 → libpocl.so.2) CTRLAVATAR_DEVICE=cpu
#   CTRLAVATAR_CHECK_TESTS=REGEX CTRLAVATAR_CHECK_BENCHES=REGEX CTRLAVATAR_CHECK_BUDGET_S=SECONDS
#
# Paths compiled into the executables (the source folder for configs and fixtures, the build
# folder for probes the tests start) are recreated there as symlinks to the copy of the tree and to
# the unpacked pack's tree when they do not exist.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
mode=${1:-}
pack=${2:-build-pack}
limit_bytes=$((64 * 1024 * 1024))

die() { echo "device-check: $*" >&2; exit 1; }

# ---------------------------------------------------------------------------------------------
pack_here() {
  local build=build-device
  export CCACHE_BASEDIR=/work CCACHE_DIR=${CCACHE_DIR:-/work/.ccache}
  local launcher=()
  command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
  cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DCTRLAVATAR_WERROR=ON -DCTRLAVATAR_BUILD_BENCH=ON \
    -DCTRLAVATAR_BENCH_MARCH=x86-64-v3 "${launcher[@]}" >/dev/null
  cmake --build "$build" -j"${CTRLAVATAR_JOBS:-2}"

  # Staged in a folder beside the pack, then one xz archive: the ~60 executables share most of
  # their (static) code, which xz's 64 MiB window finds (87 MB of executables become ~18 MB).
  local stage="$pack.stage"
  rm -rf "$pack" "$stage"
  mkdir -p "$pack" "$stage/tree" "$stage/lib"
  # Every executable of the build, stripped, at its place in the build tree (the tests start the
  # probes and the CLI by their build paths).
  local exes
  exes=$(find "$build" -type f -perm -u+x \( -name 'ctrlavatar' -o -name 'test_*' -o -name 'bench_*' -o -name '*_probe' \) \
           -not -path '*/CMakeFiles/*' | sort)
  [ -n "$exes" ] || die "no executables in $build"
  for e in $exes; do
    local rel=${e#"$build"/}
    mkdir -p "$stage/tree/$(dirname "$rel")"
    strip --strip-unneeded -o "$stage/tree/$rel" "$e"
  done
  # The generated test fixtures (numpy, at build time) travel too.
  if [ -d "$build/tests/fixtures" ]; then cp -r "$build/tests/fixtures" "$stage/tree/tests/fixtures"; fi
  # three.js for the demo's report viewer (Debian's libjs-three; not on the other machine).
  local three=/usr/share/javascript/three
  if [ -f "$three/three.min.js" ]; then
    mkdir -p "$stage/three/examples/js/loaders"
    cp "$three/three.min.js" "$stage/three/"
    cp "$three/examples/js/loaders/GLTFLoader.js" "$stage/three/examples/js/loaders/"
  fi

  # Shared libraries: the DT_NEEDED closure without glibc, OpenImageIO's plugin-only libraries as
  # stubs (tools/device_pack_libs.py says why). libOpenCL.so.1 (the ICD loader) is among them.
  # shellcheck disable=SC2086
  echo "device-check: libraries: $(python3 tools/device_pack_libs.py "$stage/lib" $exes)"
  [ -f "$stage/lib/libOpenCL.so.1" ] || die "the OpenCL ICD loader (libOpenCL.so.1) is not among the libraries"
  # The pack works here with its own libraries (stubs included) in front of the system's.
  LD_LIBRARY_PATH="$stage/lib" "$stage/tree/ctrlavatar" devices >/dev/null || die "the packed ctrlavatar does not start with the packed libraries"
  LD_LIBRARY_PATH="$stage/lib" "$stage/tree/tests/render/test_render_plot" >/dev/null ||
    die "the packed test_render_plot (PNG through OpenImageIO beside the stubs) fails with the packed libraries"

  # What the pack needs of the other machine: the newest glibc symbol version any file asks for.
  local glibc_needed
  glibc_needed=$(find "$stage/tree" "$stage/lib" -type f -perm -u+x -exec objdump -T {} + 2>/dev/null | grep -o 'GLIBC_[0-9.]*' | sort -uV | tail -1 || true)
  ctest --test-dir "$build" --show-only=json-v1 > "$pack/tests.json"
  {
    echo "{\"format\": \"ctrlavatar-device-pack\", \"version\": 1, \"archive\": \"pack.tar.xz\","
    echo " \"source_dir\": \"$root\", \"binary_dir\": \"$root/$build\","
    echo " \"built\": \"$(date -u +%Y-%m-%dT%H:%M:%SZ)\", \"commit\": \"$(git rev-parse --short HEAD 2>/dev/null || echo unknown)\","
    echo " \"built_on\": \"$(lscpu | sed -n 's/^Model name: *//p' | head -1)\", \"glibc_needed\": \"${glibc_needed#GLIBC_}\","
    echo " \"unpacked_bytes\": $(du -sb "$stage" | cut -f1)}"
  } > "$pack/manifest.json"
  tar cf - -C "$stage" . | xz -T"${CTRLAVATAR_JOBS:-2}" -9 > "$pack/pack.tar.xz"
  rm -rf "$stage"
  local size
  size=$(du -sb "$pack" | cut -f1)
  echo "device-check: pack $pack: $(echo "$exes" | wc -l) executables, $((size / 1024 / 1024)) MiB ($size bytes; limit" \
       "$limit_bytes); needs glibc >= ${glibc_needed#GLIBC_}"
  [ "$size" -lt "$limit_bytes" ] || die "the pack is $size bytes, over the 64 MiB that travels"
}

# ---------------------------------------------------------------------------------------------
# Where NVIDIA's OpenCL library is, or nothing. Quick: ldconfig's cache, then the usual folders.
find_nvidia_opencl() {
  local found
  found=$(ldconfig -p 2>/dev/null | awk '/libnvidia-opencl\.so\.1 /{print $NF; exit}')
  if [ -n "$found" ] && [ -e "$found" ]; then echo "$found"; return; fi
  local d
  for d in ${CTRLAVATAR_NVIDIA_LIB_DIRS:-/usr/lib/x86_64-linux-gnu /usr/lib64 /usr/lib /usr/local/nvidia/lib64 /usr/local/nvidia/lib \
           /usr/lib/nvidia /usr/local/cuda/lib64 /run/nvidia/driver/usr/lib/x86_64-linux-gnu}; do
    for f in "$d"/libnvidia-opencl.so.1 "$d"/libnvidia-opencl.so.[0-9]*; do
      if [ -e "$f" ]; then echo "$f"; return; fi
    done
  done
}

run_there() {
  local out=${3:-${OUT:-device-check-out}}
  mkdir -p "$out"
  out=$(cd "$out" && pwd)
  local started=$SECONDS budget=${CTRLAVATAR_CHECK_BUDGET_S:-285}
  local status="$out/device-check.json"
  # One JSON object, rewritten after every section (python3 comes with PyTorch there).
  note() {  # note KEY JSON-VALUE
    python3 - "$status" "$1" "$2" <<'PY'
import json, os, sys
path, key, value = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
doc = json.load(open(path)) if os.path.exists(path) else {"format": "ctrlavatar-device-check", "version": 1}
doc[key] = value
tmp = path + ".tmp"
json.dump(doc, open(tmp, "w"), indent=1)
os.replace(tmp, path)
PY
  }
  left() { echo $((budget - (SECONDS - started))); }
  rm -f "$status"

  local lib
  lib=$(find_nvidia_opencl || true)
  if [ -z "$lib" ]; then
    local driver="no NVIDIA driver found (no nvidia-smi)"
    command -v nvidia-smi >/dev/null && driver="driver $(timeout 5 nvidia-smi --query-gpu=driver_version,name --format=csv,noheader 2>/dev/null | head -1)"
    echo "device-check: no libnvidia-opencl.so.1 on this machine ($driver; looked in ldconfig's cache and the usual" \
         "library folders): its driver has no OpenCL, so there is nothing to check. Stopping." | tee "$out/device-check.log" >&2
    if command -v python3 >/dev/null; then
      note status '"no-nvidia-opencl"'
      note driver "$(printf '%s' "$driver" | python3 -c 'import json,sys; print(json.dumps(sys.stdin.read()))')"
    else
      printf '{"format": "ctrlavatar-device-check", "version": 1, "status": "no-nvidia-opencl"}\n' > "$status"
    fi
    exit 3
  fi
  [ -f "$pack/manifest.json" ] || die "no pack at $pack (make it here first: bash tools/device-check.sh pack)"
  pack=$(cd "$pack" && pwd)
  # Unpacked outside OUT (OUT travels back), by python's tarfile: xz(1) may be missing there.
  local unpacked=${TMPDIR:-/tmp}/ctrlavatar-pack
  rm -rf "$unpacked" && mkdir -p "$unpacked"
  python3 -c 'import sys, tarfile; tarfile.open(sys.argv[1], "r:xz").extractall(sys.argv[2])' "$pack/pack.tar.xz" "$unpacked" ||
    die "cannot unpack $pack/pack.tar.xz"
  echo "device-check: NVIDIA OpenCL: $lib" | tee "$out/device-check.log"
  note status '"running"'
  note nvidia_opencl "\"$lib\""
  command -v nvidia-smi >/dev/null && timeout 10 nvidia-smi > "$out/nvidia-smi.log" 2>&1 || true
  # The pack was linked here against a glibc at least this new.
  local need have
  need=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1])).get("glibc_needed", ""))' "$pack/manifest.json")
  have=$(ldd --version 2>/dev/null | head -1 | grep -o '[0-9]*\.[0-9]*$' || true)
  note glibc "{\"needed\": \"$need\", \"here\": \"$have\"}"
  if [ -n "$need" ] && [ -n "$have" ] && [ "$(printf '%s\n%s\n' "$need" "$have" | sort -V | head -1)" != "$need" ]; then
    # Debian 12's libstdc++ is what asks for 2.36 (our own executables for 2.35): the machine's own
    # libstdc++ (gcc 12 or newer has every GLIBCXX version we use) is tried in its place.
    mkdir -p "$unpacked/lib-set-aside"
    mv "$unpacked/lib/libstdc++.so.6" "$unpacked/lib-set-aside/" 2>/dev/null || true
    echo "device-check: warning: the pack needs glibc >= $need, this machine has $have: using this machine's libstdc++" \
         "instead of the packed one; executables may still not start" | tee -a "$out/device-check.log"
  fi

  mkdir -p "$out/icd"
  lib=$(readlink -f "$lib")  # the real file: some drivers find their own files relative to it
  echo "$lib" > "$out/icd/nvidia.icd"
  export OCL_ICD_VENDORS="$out/icd" OCL_ICD_FILENAMES="$lib"
  export LD_LIBRARY_PATH="$unpacked/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  export CTRLAVATAR_DEVICE=${CTRLAVATAR_DEVICE:-gpu} XDG_CACHE_HOME="$out/cache"

  # The compiled-in paths: the source folder → this copy of the tree, the build folder → PACK/tree.
  local src bin
  src=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["source_dir"])' "$pack/manifest.json")
  bin=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["binary_dir"])' "$pack/manifest.json")
  if [ ! -e "$src" ]; then mkdir -p "$(dirname "$src")" && ln -s "$root" "$src" || echo "device-check: cannot link $src" | tee -a "$out/device-check.log"; fi
  if [ ! -e "$bin" ]; then ln -s "$unpacked/tree" "$bin" 2>/dev/null || echo "device-check: cannot link $bin" | tee -a "$out/device-check.log"; fi
  local cli="$bin/ctrlavatar"

  # 1. the devices.
  local t0=$SECONDS
  timeout 30 "$cli" devices > "$out/devices.log" 2>&1 && rc=0 || rc=$?
  local failed=0
  [ "$rc" -eq 0 ] || failed=1
  note devices "{\"rc\": $rc, \"seconds\": $((SECONDS - t0)), \"selected\": $(sed -n 's/^selected: //p' "$out/devices.log" | head -1 | python3 -c 'import json,sys; print(json.dumps(sys.stdin.read().strip()))')}"
  echo "device-check: devices rc=$rc ($(sed -n 's/^selected: //p' "$out/devices.log" | head -1))" | tee -a "$out/device-check.log"

  # 2. the tests: each under its own cap, all within the section's cap; results as they come.
  local cap=$(( $(left) < 110 ? $(left) : 110 ))
  python3 - "$pack/tests.json" "$out" "$cap" <<'PY' && rc=0 || rc=$?
import json, os, re, subprocess, sys, time
tests_json, out, cap = sys.argv[1], sys.argv[2], float(sys.argv[3])
only = re.compile(os.environ.get("CTRLAVATAR_CHECK_TESTS", ""))
doc = json.load(open(tests_json))
start, results = time.time(), []
for t in doc.get("tests", []):
    name, cmd = t["name"], t.get("command", [])
    props = {p["name"]: p["value"] for p in t.get("properties", [])}
    row = {"name": name}
    if not cmd or os.path.basename(cmd[0]) in ("bash", "sh"):  # fuzz replay needs clang: not here
        row["status"] = "skipped"
    elif not only.search(name):
        row["status"] = "skipped (CTRLAVATAR_CHECK_TESTS)"
    elif time.time() - start > cap - 5:
        row["status"] = "not run (section time cap)"
    else:
        env = dict(os.environ)
        for kv in props.get("ENVIRONMENT", []):
            k, _, v = kv.partition("=")
            env[k] = v
        t0 = time.time()
        try:
            p = subprocess.run(cmd, cwd=props.get("WORKING_DIRECTORY"), env=env, capture_output=True, text=True,
                               timeout=max(5.0, min(60.0, cap - (time.time() - start))))
            row["status"] = "passed" if p.returncode == 0 else "failed (rc %d)" % p.returncode
            log = p.stdout + p.stderr
        except subprocess.TimeoutExpired as e:
            row["status"] = "timed out"
            log = (e.stdout or b"").decode(errors="replace") if isinstance(e.stdout, bytes) else (e.stdout or "")
        except OSError as e:
            row["status"] = "could not start: %s" % e
            log = ""
        row["seconds"] = round(time.time() - t0, 2)
        open(os.path.join(out, "test-%s.log" % name), "w").write(log)
    results.append(row)
    print("%-40s %s" % (name, row["status"]), flush=True)
    json.dump(results, open(os.path.join(out, "tests.json"), "w"), indent=1)
sys.exit(0 if all(r["status"] == "passed" or r["status"].startswith("skipped") for r in results) else 1)
PY
  [ "$rc" -eq 0 ] || failed=1
  note tests "{\"rc\": $rc, \"results\": \"tests.json\"}"
  echo "device-check: tests rc=$rc ($(grep -c '"passed"' "$out/tests.json" 2>/dev/null || echo 0) passed)" | tee -a "$out/device-check.log"

  # 3. the benchmarks: PyTorch on the GPU first (bench_nn puts its rows beside ours).
  t0=$SECONDS
  cap=$(( $(left) < 35 ? $(left) : 35 ))
  timeout "$cap" python3 bench/peers/torch_mlp.py --device cuda --repeats 3 --out "$out/nn_torch_cuda.json" > "$out/torch.log" 2>&1 && rc=0 || rc=$?
  note torch_peer "{\"rc\": $rc, \"seconds\": $((SECONDS - t0))}"
  [ -f "$out/nn_torch_cuda.json" ] && export CTRLAVATAR_NN_TORCH_JSON="$out/nn_torch_cuda.json"
  local bench_rows="" b
  for b in "$bin"/bench/bench_*; do
    [ -x "$b" ] || continue
    local name=${b##*/bench_}
    if [[ ! "$name" =~ ${CTRLAVATAR_CHECK_BENCHES:-.} ]]; then continue; fi
    cap=$(( $(left) - 50 ))  # keep 50 s for the demo
    [ "$cap" -gt 45 ] && cap=45
    if [ "$cap" -lt 5 ]; then bench_rows+="\"$name\": \"not run (time cap)\", "; continue; fi
    t0=$SECONDS
    timeout "$cap" "$b" --json "$out/bench_$name.json" > "$out/bench_$name.log" 2>&1 && rc=0 || rc=$?
    bench_rows+="\"$name\": {\"rc\": $rc, \"seconds\": $((SECONDS - t0))}, "
    echo "device-check: bench $name rc=$rc ($((SECONDS - t0)) s)" | tee -a "$out/device-check.log"
    note benches "{${bench_rows%, }}"
  done

  # 4. the demo on the GPU: a tiny synthetic subject, checked, and its report.
  t0=$SECONDS
  cap=$(( $(left) < 60 ? $(left) : 60 ))
  if [ "$cap" -ge 10 ]; then
    # timeout signals its whole process group: the running step goes with the shell.
    timeout "$cap" bash -c 'set -e
      cli=$1 out=$2 pack=$3
      mkdir -p "$out/demo"
      "$cli" smoke
      "$cli" view builtin --out "$out/demo/builtin-body.png"
      "$cli" synth --preset tiny --seed 1 --overwrite --out "$out/demo/subject"
      "$cli" check "$out/demo/subject"
      "$cli" report "$out/demo" --three "$pack/three" || true' demo "$cli" "$out" "$unpacked" > "$out/demo.log" 2>&1 && rc=0 || rc=$?
  else
    rc=124
  fi
  [ "$rc" -eq 0 ] || failed=1
  note demo "{\"rc\": $rc, \"seconds\": $((SECONDS - t0))}"
  note status '"done"'
  note seconds "$((SECONDS - started))"
  echo "device-check: done in $((SECONDS - started)) s; results in $out" | tee -a "$out/device-check.log"
  return "$failed"  # 1 when the devices, a test or the demo failed (bench rows carry their own rc)
}

case "$mode" in
  pack) pack_here ;;
  run) run_there "$@" ;;
  *) echo "usage: bash tools/device-check.sh pack [PACK] | run [PACK] [OUT]" >&2; exit 2 ;;
esac
