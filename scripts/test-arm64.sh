#!/usr/bin/env bash
# Portability checks, not part of the default test run (slow):
#   arm64     cross-compiles with Debian's g++-aarch64-linux-gnu against the
#             arm64 -dev packages (multiarch) and runs the unit, oracle (where
#             fixtures are present) and tiny-weight CLI tests under
#             qemu-aarch64 (ctest with CMAKE_CROSSCOMPILING_EMULATOR).
#   baseline  builds for plain x86-64 (-march=x86-64) and runs the same tests
#             with BLENDEDPC_KERNEL=portable (no AVX2/AVX-512 kernels), so each
#             kernel path is exercised (tests/nn/kernel_paths_test.cpp forces
#             every path the CPU has in any build).
# usage: scripts/test-arm64.sh [arm64|baseline|all] (default all)
# Environment: JOBS (default 2), BLENDEDPC_FIXTURES, CTEST_REGEX (extra -R filter),
#              CTEST_EXCLUDE (extra -E filter). Under qemu-user a test runs 13-40x
#              slower than natively (measured on a 2-core Zen 3): the three labels
#              take about 2650 CPU-s natively with the portable kernels, 4-14 hours
#              emulated on 2 cores; CTEST_EXCLUDE leaves out the heaviest.
# Installs what it needs (root or sudo): the cross compiler, qemu-user and the
# :arm64 -dev packages. Build trees: build-arm64/, build-baseline/.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
root="$PWD"
what="${1:-all}"
jobs="${JOBS:-2}"
export BLENDEDPC_FIXTURES="${BLENDEDPC_FIXTURES:-$root/../shared/fixtures}"
labels='^(unit|oracle|tiny)$'

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; fi
apt_install() {
  local missing=()
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  echo "test-arm64.sh: installing ${missing[*]}" >&2
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null 2>&1 || {
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
  }
}

run_ctest() {  # build dir, then extra env
  local dir="$1"; shift
  local extra=()
  [ -n "${CTEST_REGEX:-}" ] && extra+=(-R "$CTEST_REGEX")
  [ -n "${CTEST_EXCLUDE:-}" ] && extra+=(-E "$CTEST_EXCLUDE")
  env "$@" ctest --test-dir "$dir" -L "$labels" --output-on-failure --timeout 3000 -j "$jobs" "${extra[@]}"
}

arm64() {
  if ! dpkg --print-foreign-architectures | grep -qx arm64; then
    $SUDO dpkg --add-architecture arm64
    $SUDO apt-get update -qq
  fi
  apt_install g++-aarch64-linux-gnu qemu-user \
    libc6:arm64 libstdc++6:arm64 libgomp1:arm64 \
    libopenblas-dev:arm64 libpng-dev:arm64 zlib1g-dev:arm64 libgtest-dev:arm64 libssl-dev:arm64 liblzf-dev:arm64 \
    libeigen3-dev nlohmann-json3-dev libcli11-dev
  cmake -S . -B build-arm64 -DCMAKE_BUILD_TYPE=Release -DBLENDEDPC_BUILD_TESTS=ON \
    -DCMAKE_TOOLCHAIN_FILE="$root/cmake/toolchains/aarch64-linux-gnu.cmake" \
    ${CCACHE:+-DCMAKE_CXX_COMPILER_LAUNCHER=ccache}
  nice cmake --build build-arm64 -j "$jobs"
  file build-arm64/tools/blendedpc/blendedpc* | grep -q 'ARM aarch64' || { echo "not an arm64 binary" >&2; exit 1; }
  build-arm64/tools/blendedpc/blendedpc --version  # the wrapper: qemu-aarch64 (see the toolchain file)
  run_ctest build-arm64
}

baseline() {
  cmake -S . -B build-baseline -DCMAKE_BUILD_TYPE=Release -DBLENDEDPC_BUILD_TESTS=ON -DBLENDEDPC_NATIVE=OFF \
    -DCMAKE_CXX_FLAGS=-march=x86-64 -DCMAKE_C_FLAGS=-march=x86-64 ${CCACHE:+-DCMAKE_CXX_COMPILER_LAUNCHER=ccache}
  nice cmake --build build-baseline -j "$jobs"
  BLENDEDPC_KERNEL=portable build-baseline/tools/blendedpc/blendedpc --version
  run_ctest build-baseline BLENDEDPC_KERNEL=portable
}

case "$what" in
  arm64) arm64 ;;
  baseline) baseline ;;
  all) baseline; arm64 ;;
  *) echo "usage: $0 [arm64|baseline|all]" >&2; exit 2 ;;
esac
