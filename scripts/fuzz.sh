#!/usr/bin/env bash
# Builds and runs the libFuzzer harnesses of tests/fuzz (clang, ASan+UBSan).
# Usage: scripts/fuzz.sh [--seconds N | --runs N] [--build-only] [--no-build] [target ...]
#   --seconds N   fuzz each target for N seconds (default 60)
#   --runs N      or for N executions each (libFuzzer -runs)
#   --build-only  configure and build, run nothing
#   --no-build    use the binaries already built
#   target        ply pcd lzf xyz npy npz obj point_values safetensors csv shapetalk tokenizer
#                 (default: all, one after another)
# Environment: FUZZ_BUILD_DIR (default build-fuzz), CLANG_CXX / CLANG_CC (default clang++-14 or
#   clang++), JOBS (default 2), FUZZ_RSS_MB (default 2048: a run that uses more is a finding).
# The seed corpus (tests/fuzz/corpus/<target>) is copied to <build>/corpus/<target>, where new
# inputs accumulate; crashes go to <build>/artifacts/<target>/ (turn each into a regression
# input under tests/fuzz/regressions/<target>/). Exit 77 where clang or libFuzzer is absent,
# 1 on a finding.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"

seconds=60 runs="" build=1 run=1
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds="$2"; shift 2 ;;
    --runs) runs="$2"; shift 2 ;;
    --build-only) run=0; shift ;;
    --no-build) build=0; shift ;;
    -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
    -*) echo "fuzz.sh: unknown option $1" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
all=(ply pcd lzf xyz npy npz obj point_values safetensors csv shapetalk tokenizer)
[ ${#targets[@]} -gt 0 ] || targets=("${all[@]}")

dir="${FUZZ_BUILD_DIR:-build-fuzz}"
cxx="${CLANG_CXX:-}"
cc="${CLANG_CC:-}"
if [ -z "$cxx" ]; then
  for c in clang++-14 clang++; do command -v "$c" >/dev/null 2>&1 && { cxx="$c"; break; }; done
fi
if [ -z "$cc" ]; then
  for c in clang-14 clang; do command -v "$c" >/dev/null 2>&1 && { cc="$c"; break; }; done
fi
if [ -z "$cxx" ] || [ -z "$cc" ]; then
  echo "fuzz.sh: skipped: clang is not installed (apt-get install clang-14 libclang-rt-14-dev)"
  exit 77
fi
probe="$(mktemp -d)"
trap 'rm -rf "$probe"' EXIT
printf '#include <cstddef>\n#include <cstdint>\nextern "C" int LLVMFuzzerTestOneInput(const uint8_t*, size_t) { return 0; }\n' \
  > "$probe/p.cpp"
if ! "$cxx" -fsanitize=fuzzer,address,undefined "$probe/p.cpp" -o "$probe/p" >/dev/null 2>&1; then
  echo "fuzz.sh: skipped: $cxx cannot link libFuzzer (apt-get install libclang-rt-14-dev)"
  exit 77
fi

if [ "$build" = 1 ]; then
  gen=()  # Ninja for a new tree, where installed (an existing tree keeps its generator)
  if [ ! -f "$dir/CMakeCache.txt" ] && command -v ninja >/dev/null 2>&1; then gen=(-G Ninja); fi
  cmake "${gen[@]}" -S . -B "$dir" -DBLENDEDPC_FUZZ=ON -DBLENDEDPC_BUILD_TESTS=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_COMPILER="$cxx" -DCMAKE_C_COMPILER="$cc" >/dev/null
  cmake --build "$dir" -j "${JOBS:-2}" --target $(printf 'fuzz_%s ' "${targets[@]}")
fi
[ "$run" = 1 ] || exit 0

status=0
for t in "${targets[@]}"; do
  bin="$dir/tests/fuzz/fuzz_$t"
  [ -x "$bin" ] || { echo "fuzz.sh: $bin is not built" >&2; exit 1; }
  work="$dir/corpus/$t"
  art="$dir/artifacts/$t"
  mkdir -p "$work" "$art"
  [ -d "tests/fuzz/corpus/$t" ] && cp -n "tests/fuzz/corpus/$t"/* "$work"/ 2>/dev/null || true
  limit=(-max_total_time="$seconds")
  [ -n "$runs" ] && limit=(-runs="$runs")
  log="$dir/fuzz-$t.log"
  if [ -n "$runs" ]; then budget="$runs runs"; else budget="$seconds s"; fi
  echo "== fuzz_$t ($budget)"
  if ASAN_OPTIONS="detect_leaks=0:allocator_may_return_null=1" UBSAN_OPTIONS="print_stacktrace=1" \
     "$bin" "${limit[@]}" -rss_limit_mb="${FUZZ_RSS_MB:-2048}" -malloc_limit_mb="${FUZZ_RSS_MB:-2048}" \
       -timeout=10 -print_final_stats=1 -artifact_prefix="$art/" "$work" >"$log" 2>&1; then
    execs="$(grep -m1 'stat::number_of_executed_units' "$log" | awk '{print $2}')"
    echo "   ok: ${execs:-?} executions, corpus $(ls "$work" | wc -l) inputs"
  else
    echo "   FINDING: see $log and $art" >&2
    grep -m5 -E 'ERROR|runtime error|SUMMARY|deadly|timeout|out-of-memory' "$log" >&2 || true
    status=1
  fi
done
exit $status
