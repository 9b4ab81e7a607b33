#!/usr/bin/env bash
# Installs every Debian 12 package that ctrlavatar's build, tests, fuzzers and demo need.
# Idempotent: packages already present are skipped, and `apt-get update` runs only when
# something is missing. Run as root (or with sudo available).
set -euo pipefail

PACKAGES=(
  # toolchain
  cmake g++ make pkg-config
  # OpenCL: loader, headers, the PoCL CPU driver, and clinfo for diagnostics
  ocl-icd-opencl-dev opencl-headers opencl-clhpp-headers pocl-opencl-icd clinfo
  # numerics and assets
  libclblast-dev libeigen3-dev libopenimageio-dev libtinygltf-dev libtinyobjloader-dev
  # CLI parsing (subcommands, --help on each) and SHA-256 for the program cache
  libcli11-dev libssl-dev
  # tests
  libgtest-dev
  # what comes next: SMPL-X .npz (zip), JSON configs, CMU motion files, an independent glTF reader,
  # numpy test fixtures, fuzzing
  libzip-dev nlohmann-json3-dev assimp-testmodels libassimp-dev python3-numpy
  clang libfuzzer-14-dev libclang-rt-14-dev
  # the formatting check of the C++ sources (tests/format)
  clang-format
  # real glTF clients for the export tests (tests/host/stages/export_clients_test.cpp): Blender's
  # importer, headless; three.js r111's GLTFLoader in headless Chromium (also the report's viewer and
  # its browser test)
  blender chromium libjs-three
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "install-deps: done"
