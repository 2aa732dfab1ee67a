#!/usr/bin/env bash
# Installs the build into a temporary prefix and uses it as a user would:
# the installed binary (its --version, `info` on a bundled model, `segment`
# with the bundled models found relative to the binary, a tiny-weight edit)
# and a consumer project built with find_package(blendedpc) and pkg-config.
# usage: install_test.sh BUILD_DIR SOURCE_DIR MAKE_TINY_WEIGHTS CMAKE
set -euo pipefail
build="$1" src="$2" tiny_tool="$3" cmake="$4"
work="$(mktemp -d "${TMPDIR:-/tmp}/blendedpc-install-test.XXXXXX")"
trap 'rm -rf "$work"' EXIT
prefix="$work/prefix"
fail() { echo "install test: $*" >&2; exit 1; }

"$cmake" --install "$build" --prefix "$prefix" >"$work/install.log" 2>&1 || { cat "$work/install.log" >&2; fail "cmake --install failed"; }
bin="$prefix/bin/blendedpc"
[ -x "$bin" ] || fail "no $bin"
for f in share/blendedpc/models/inpaint-e-chair.safetensors share/blendedpc/models/pointnet-seg-chair.safetensors \
         share/blendedpc/scripts/convert.py share/blendedpc/scripts/get-models.sh \
         lib/cmake/blendedpc/blendedpcConfig.cmake lib/cmake/blendedpc/blendedpcConfigVersion.cmake \
         lib/pkgconfig/blendedpc.pc include/blendedpc/nn/ops.hpp; do
  ls "$prefix"/$f >/dev/null 2>&1 || ls "$prefix"/lib*/${f#lib/} >/dev/null 2>&1 || fail "not installed: $f"
done

# Run from elsewhere, with no BLENDEDPC_MODELS and an empty XDG data home:
# the models must come from <exe>/../share/blendedpc/models.
cd "$work"
unset BLENDEDPC_MODELS
export XDG_DATA_HOME="$work/xdg" HOME="$work"
"$bin" --version | tee "$work/version.txt"
grep -q '^kernels: ' "$work/version.txt" || fail "--version names no kernel path"
grep -q '^openblas: ' "$work/version.txt" || fail "--version names no OpenBLAS"
"$bin" info "$prefix/share/blendedpc/models/inpaint-e-chair.safetensors" >"$work/info.txt" || fail "info failed"
grep -qi 'inpaint' "$work/info.txt" || { cat "$work/info.txt"; fail "info does not describe an Inpaint-E file"; }

# A chair of boxes (seat, back, four legs) with part labels in the segmenter's order.
/usr/bin/env python3 - "$work/chair.xyz" "$work/labels.txt" <<'PY'
import random, sys
random.seed(3)
boxes = [(-.25, .25, .40, .46, -.25, .25, 1), (-.25, .25, .46, 1.0, -.25, -.20, 0)]
for sx in (-1, 1):
    for sz in (-1, 1):
        boxes.append((sx * .22 - .03, sx * .22 + .03, 0, .40, sz * .22 - .03, sz * .22 + .03, 2))
with open(sys.argv[1], "w") as p, open(sys.argv[2], "w") as l:
    for i in range(3000):
        x0, x1, y0, y1, z0, z1, lab = boxes[i % len(boxes)]
        p.write("%.5f %.5f %.5f\n" % (random.uniform(x0, x1), random.uniform(y0, y1), random.uniform(z0, z1)))
        l.write("%d\n" % lab)
PY
"$bin" segment --quiet --in "$work/chair.xyz" --category chair --out "$work/seg.ply" >"$work/seg.txt" 2>&1 \
  || { cat "$work/seg.txt"; fail "segment with the bundled models (found from the binary) failed"; }
grep -q "$prefix/bin/../share/blendedpc/models\|$prefix/share/blendedpc/models" "$work/seg.txt" \
  || { cat "$work/seg.txt"; fail "segment did not use the installed models"; }

"$tiny_tool" --out "$work/tiny" >/dev/null
"$bin" edit --quiet --in "$work/chair.xyz" --category chair --prompt "shorter legs" --part leg \
  --labels "$work/labels.txt" --models "$work/tiny" --steps 6 --t-r 2 --no-upsample --out "$work/edit" \
  >"$work/edit.txt" 2>&1 || { cat "$work/edit.txt"; fail "tiny-weight edit failed"; }
[ -s "$work/edit/output.ply" ] || fail "the edit wrote no output.ply"
BLENDEDPC_MODELS="$work/tiny" "$bin" edit --quiet --in "$work/chair.xyz" --category chair --prompt "shorter legs" \
  --part leg --labels "$work/labels.txt" --steps 6 --t-r 2 --no-upsample --out "$work/edit-env" \
  >"$work/edit-env.txt" 2>&1 || { cat "$work/edit-env.txt"; fail "edit with BLENDEDPC_MODELS failed"; }
cmp -s "$work/edit/output.ply" "$work/edit-env/output.ply" || fail "--models and BLENDEDPC_MODELS gave different edits"

# A consumer: find_package(blendedpc), and the same source through pkg-config.
"$cmake" -S "$src/tests/install/consumer" -B "$work/consumer" -DCMAKE_PREFIX_PATH="$prefix" \
  -DCMAKE_BUILD_TYPE=Release >"$work/consumer.log" 2>&1 || { cat "$work/consumer.log"; fail "consumer configure failed"; }
"$cmake" --build "$work/consumer" >>"$work/consumer.log" 2>&1 || { cat "$work/consumer.log"; fail "consumer build failed"; }
"$work/consumer/consumer" | tee "$work/consumer.txt"
grep -q '^sha256(abc) ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad$' "$work/consumer.txt" \
  || fail "consumer printed the wrong digest"
libdir="$(dirname "$(find "$prefix" -name blendedpc.pc | head -1)")"
PKG_CONFIG_PATH="$libdir" pkg-config --exists blendedpc || fail "pkg-config does not find blendedpc.pc"
# shellcheck disable=SC2046
c++ -std=c++20 -O1 "$src/tests/install/consumer/main.cpp" -o "$work/consumer-pc" \
  $(PKG_CONFIG_PATH="$libdir" pkg-config --cflags --libs blendedpc) 2>"$work/pc.log" \
  || { cat "$work/pc.log"; fail "build through pkg-config failed"; }
"$work/consumer-pc" | grep -q 'ba7816bf8f01cfea' || fail "pkg-config consumer printed the wrong digest"
echo "install test: ok"
