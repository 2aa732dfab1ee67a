#!/usr/bin/env bash
# examples/edit_minimal on tiny weights: its output equals `blendedpc edit`'s
# output.ply byte for byte (same input, category, prompt, part and a short schedule).
# usage: edit_minimal_test.sh EDIT_MINIMAL BLENDEDPC MAKE_TINY_WEIGHTS SCRATCH
set -euo pipefail
example="$1" bin="$2" tiny_tool="$3" work="$4"
rm -rf "$work"
mkdir -p "$work"
fail() { echo "edit_minimal test: $*" >&2; exit 1; }

"$tiny_tool" --out "$work/tiny" >/dev/null
# A chair of boxes (seat, back, four legs), Y up.
/usr/bin/env python3 - "$work/chair.xyz" <<'PY'
import random, sys
random.seed(5)
boxes = [(-.25, .25, .40, .46, -.25, .25), (-.25, .25, .46, 1.0, -.25, -.20)]
for sx in (-1, 1):
    for sz in (-1, 1):
        boxes.append((sx * .22 - .03, sx * .22 + .03, 0, .40, sz * .22 - .03, sz * .22 + .03))
with open(sys.argv[1], "w") as p:
    for i in range(3000):
        x0, x1, y0, y1, z0, z1 = boxes[i % len(boxes)]
        p.write("%.5f %.5f %.5f\n" % (random.uniform(x0, x1), random.uniform(y0, y1), random.uniform(z0, z1)))
PY
"$example" "$work/tiny" "$work/chair.xyz" "$work/example.ply" "shorter legs" chair leg 4 2 >"$work/example.txt" 2>&1 \
  || { cat "$work/example.txt"; fail "the example failed"; }
grep -q '^edited chair (leg): ' "$work/example.txt" || { cat "$work/example.txt"; fail "the example printed no summary"; }
"$bin" edit --quiet --in "$work/chair.xyz" --category chair --prompt "shorter legs" --part leg \
  --steps 4 --upsample-steps 4 --t-r 2 --models "$work/tiny" --out "$work/cli" >"$work/cli.txt" 2>&1 || { cat "$work/cli.txt"; fail "the CLI edit failed"; }
cmp "$work/example.ply" "$work/cli/output.ply" || fail "the example's output differs from the CLI's output.ply"
# Bad input: exit 2 with the library's message.
if "$example" "$work/tiny" "$work/missing.ply" "$work/x.ply" >"$work/bad.txt" 2>&1; then fail "a missing input succeeded"; fi
"$example" "$work/tiny" "$work/missing.ply" "$work/x.ply" >/dev/null 2>&1 || rc=$?
[ "${rc:-0}" -eq 2 ] || fail "a missing input gave exit ${rc:-0}, expected 2"
grep -q 'missing.ply' "$work/bad.txt" || { cat "$work/bad.txt"; fail "the error names no file"; }
[ ! -e "$work/x.ply" ] || fail "a failed edit wrote an output"
echo "edit_minimal test: ok"
