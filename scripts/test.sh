#!/usr/bin/env bash
# The test command: setup, configure, build, run every ctest label.
# Usage: scripts/test.sh [extra ctest args...]
# Environment: BUILD_DIR (default build), BLENDEDPC_FIXTURES (default ../shared/fixtures),
#              JOBS (default nproc).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"
scripts/setup.sh

build="${BUILD_DIR:-build}"
jobs="${JOBS:-$(nproc)}"
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DBLENDEDPC_BUILD_TESTS=ON >/dev/null
cmake --build "$build" -j "$jobs"

# The IO and weights suites (untrusted-input parsers) also run under ASan+UBSan.
if [ "${BLENDEDPC_SKIP_SANITIZE:-0}" != "1" ]; then
  san="${build}-sanitize"
  cmake -S . -B "$san" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DBLENDEDPC_BUILD_TESTS=ON \
    -DBLENDEDPC_SANITIZE_ADDRESS=ON -DBLENDEDPC_SANITIZE_UNDEFINED=ON >/dev/null
  san_targets=()
  for t in test_weights test_io; do
    if [ -d "tests/${t#test_}" ]; then san_targets+=("$t"); fi
  done
  if [ ${#san_targets[@]} -gt 0 ]; then
    cmake --build "$san" -j "$jobs" --target "${san_targets[@]}"
    for t in "${san_targets[@]}"; do
      echo "== $t under ASan+UBSan"
      ASAN_OPTIONS=detect_leaks=0 "$san/tests/$t" --gtest_brief=1 || { echo "sanitizer run of $t failed" >&2; exit 1; }
    done
  fi
fi

cd "$build"
ctest --output-on-failure -j "$jobs" "$@"
