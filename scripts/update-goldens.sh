#!/usr/bin/env bash
# Regenerates the regression goldens in data/goldens/ from the current build
# (they guard against unintended changes; they prove nothing about correctness).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${BUILD_DIR:-$here/build}"
cmake --build "$build" -j "$(nproc)" --target test_cli blendedpc make-tiny-weights
BLENDEDPC_UPDATE_GOLDENS=1 "$build/tests/test_cli" --gtest_filter='EditCli.GoldenRegression*'
git -C "$here" diff --stat -- data/goldens
