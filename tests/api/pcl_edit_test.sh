#!/usr/bin/env bash
# examples/pcl_edit on tiny weights: PCL reads a binary PLY chair, the example
# edits it and saves a PCD; that PCD holds exactly the points of the CLI's
# output.ply for the same input and a short schedule (GD 0 with no subsampling).
# usage: pcl_edit_test.sh PCL_EDIT BLENDEDPC MAKE_TINY_WEIGHTS SCRATCH
set -euo pipefail
example="$1" bin="$2" tiny_tool="$3" work="$4"
rm -rf "$work"
mkdir -p "$work"
fail() { echo "pcl_edit test: $*" >&2; exit 1; }

"$tiny_tool" --out "$work/tiny" >/dev/null
mkdir -p "$work/no-models"  # metrics: GD only (no classifier, no CLIP)
/usr/bin/env python3 - "$work/chair.ply" <<'PY'
import random, struct, sys
random.seed(9)
boxes = [(-.25, .25, .40, .46, -.25, .25), (-.25, .25, .46, 1.0, -.25, -.20)]
for sx in (-1, 1):
    for sz in (-1, 1):
        boxes.append((sx * .22 - .03, sx * .22 + .03, 0, .40, sz * .22 - .03, sz * .22 + .03))
n = 3000
with open(sys.argv[1], "wb") as f:
    f.write(b"ply\nformat binary_little_endian 1.0\nelement vertex %d\n" % n)
    f.write(b"property float x\nproperty float y\nproperty float z\nend_header\n")
    for i in range(n):
        x0, x1, y0, y1, z0, z1 = boxes[i % len(boxes)]
        f.write(struct.pack("<3f", random.uniform(x0, x1), random.uniform(y0, y1), random.uniform(z0, z1)))
PY
"$example" "$work/tiny" "$work/chair.ply" "$work/edited.pcd" "shorter legs" chair leg 4 2 >"$work/example.txt" 2>&1 \
  || { cat "$work/example.txt"; fail "the example failed"; }
"$bin" edit --quiet --in "$work/chair.ply" --category chair --prompt "shorter legs" --part leg \
  --steps 4 --upsample-steps 4 --t-r 2 --models "$work/tiny" --out "$work/cli" >"$work/cli.txt" 2>&1 || { cat "$work/cli.txt"; fail "the CLI edit failed"; }
"$bin" metrics --source "$work/cli/output.ply" --edited "$work/edited.pcd" --subsample none --models "$work/no-models" \
  --json >"$work/metrics.json" 2>"$work/metrics.err" || { cat "$work/metrics.err"; fail "metrics failed"; }
/usr/bin/env python3 - "$work/metrics.json" <<'PY' || fail "the example's PCD differs from the CLI's output.ply"
import json, sys
m = json.load(open(sys.argv[1]))
assert m["points"]["source"] == m["points"]["edited"], m["points"]
assert m["gd"]["chamfer"] == 0.0, m["gd"]
PY
echo "pcl_edit test: ok"
