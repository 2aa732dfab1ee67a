#!/usr/bin/env bash
# The test command: setup, configure, build, run every ctest label.
# Usage: scripts/test.sh [extra ctest args...]
# Environment: BUILD_DIR (default build), BLENDEDPC_FIXTURES (default ../shared/fixtures),
#              BLENDEDPC_REALDATA (default ../shared/realdata), JOBS (default nproc),
#              BLENDEDPC_SKIP_SANITIZE=1 (no ASan+UBSan pass).
# Tests whose data is absent skip with a message; the summary at the end counts
# them by reason (no fixtures, no real data, no Chromium, ...).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"
scripts/setup.sh

build="${BUILD_DIR:-build}"
jobs="${JOBS:-$(nproc)}"
# Ninja, where installed, for a new build tree (an existing tree keeps its generator).
generator() {  # generator DIR: the -G arguments for configuring DIR
  if [ ! -f "$1/CMakeCache.txt" ] && command -v ninja >/dev/null 2>&1; then echo "-G Ninja"; fi
}
# ccache, where installed, makes a rebuild of unchanged sources free.
launcher=()
if command -v ccache >/dev/null 2>&1; then launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache); fi
# The PCL interop and its tests (label pcl) are built where PCL is installed
# (scripts/setup.sh --with-pcl); elsewhere the label holds one skipped test.
pcl=()
if dpkg -s libpcl-dev >/dev/null 2>&1; then pcl=(-DBLENDEDPC_WITH_PCL=ON); fi
cmake $(generator "$build") -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DBLENDEDPC_BUILD_TESTS=ON "${launcher[@]}" "${pcl[@]}" >/dev/null
phase=$SECONDS
cmake --build "$build" -j "$jobs"
echo "== build: $((SECONDS - phase)) s"

# The untrusted-input suites run under ASan+UBSan: the IO and weights suites, the fuzz
# corpus and regression replay, and the bad-input catalogue through the sanitized CLI
# (tests/cli/bad_input_catalogue.cpp; it builds blendedpc and make-tiny-weights in that tree).
if [ "${BLENDEDPC_SKIP_SANITIZE:-0}" != "1" ]; then
  san="${build}-sanitize"
  # -O1 -g1: what the sanitizers need for speed and line numbers, at a fraction of -O2 -g's compile time.
  cmake $(generator "$san") -S . -B "$san" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DBLENDEDPC_BUILD_TESTS=ON "${launcher[@]}" \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
    -DBLENDEDPC_SANITIZE_ADDRESS=ON -DBLENDEDPC_SANITIZE_UNDEFINED=ON >/dev/null
  san_targets=()
  for t in test_weights test_io test_fuzz_replay; do
    d="${t#test_}"; [ "$t" = test_fuzz_replay ] && d=fuzz
    if [ -d "tests/$d" ]; then san_targets+=("$t"); fi
  done
  if [ -f tests/cli/bad_input_catalogue.cpp ]; then san_targets+=(test_cli_catalogue blendedpc make-tiny-weights); fi
  if [ ${#san_targets[@]} -gt 0 ]; then
    phase=$SECONDS
    cmake --build "$san" -j "$jobs" --target "${san_targets[@]}"
    echo "== sanitizer build: $((SECONDS - phase)) s"
    for t in "${san_targets[@]}"; do
      case "$t" in blendedpc|make-tiny-weights) continue ;; esac
      exe="$san/tests/$t"
      [ "$t" = test_fuzz_replay ] && exe="$san/tests/fuzz/$t"
      echo "== $t under ASan+UBSan"
      ASAN_OPTIONS=detect_leaks=0 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
        "$exe" --gtest_brief=1 || { echo "sanitizer run of $t failed" >&2; exit 1; }
    done
  fi
fi

cd "$build"
rc=0
phase=$SECONDS
ctest --output-on-failure -j "$jobs" --output-junit ctest-junit.xml "$@" || rc=$?
echo "== ctest: $((SECONDS - phase)) s"
if [ -f ctest-junit.xml ]; then /usr/bin/python3 "$here/scripts/test-summary.py" ctest-junit.xml || true; fi
exit "$rc"
