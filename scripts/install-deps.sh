#!/usr/bin/env bash
# Installs every Debian package Waymark needs to build and test. Idempotent: packages
# already present are skipped; `apt-get update` runs first only when something is missing.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev libcgal-dev libgmp-dev libmpfr-dev libboost-dev
  libembree-dev libtbb-dev
  libassimp-dev libtet1.5-dev libopenmesh-dev
  nlohmann-json3-dev libcli11-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  # The trainer: LibTorch, and OpenBLAS so it does not fall back to the reference BLAS.
  libtorch-dev libopenblas0-pthread
  # glTF export; the viewer test (headless Chromium, PNG screenshots).
  libtinygltf-dev chromium libpng-dev
  # Fuzzing and the sanitizer build (clang with libFuzzer and the sanitizer runtimes).
  clang libclang-rt-14-dev
)
# The viewer is bundled with npm at build time: Debian's npm, unless a Node.js with npm is
# already installed (e.g. from NodeSource, whose nodejs package ships npm itself).
if ! command -v npm > /dev/null; then PACKAGES+=(npm); fi

missing=()
for p in "${PACKAGES[@]}"; do
  if [ "$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null || true)" != "install ok installed" ]; then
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
$SUDO apt-get update
$SUDO apt-get install -y --no-install-recommends "${missing[@]}"
