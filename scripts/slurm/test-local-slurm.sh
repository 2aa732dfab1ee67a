#!/usr/bin/env bash
# The Slurm test (ctest label `slurm`): a single-node Slurm on localhost
# (local-cluster.sh), a 3-task eval-array.sbatch on tiny weights and a handful
# of real ShapeTalk rows, its dependent merge job; the merged report must equal
# the report of the same rows run unsharded. Exit 0 pass, 1 fail, 77 skip
# (Slurm/munge not installable or not startable, or the data is absent).
#
#   scripts/slurm/test-local-slurm.sh BLENDEDPC MAKE_TINY_WEIGHTS [WORK_DIR]
# Data: $BLENDEDPC_REALDATA (default ../shared/realdata) and
# $BLENDEDPC_FIXTURES (default ../shared/fixtures) beside the source tree.
set -uo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
SRC="$(cd "$HERE/../.." && pwd)"
BLENDEDPC="$(realpath "${1:?usage: $0 BLENDEDPC MAKE_TINY_WEIGHTS [WORK_DIR]}")"
TINY="$(realpath "${2:?}")"
W="${3:-$(mktemp -d /tmp/bpc-slurm-test.XXXXXX)}"
REALDATA="${BLENDEDPC_REALDATA:-$SRC/../shared/realdata}"
FIXTURES="${BLENDEDPC_FIXTURES:-$SRC/../shared/fixtures}"
CSV="$REALDATA/shapetalk_restricted/csv/blendedpc_v0_chair_test_head20.csv"
CHAIR="$(ls "$FIXTURES"/shapetalk/chair/ShapeNet/*.npz 2>/dev/null | head -n1)"
ROWS=6          # a handful of rows
DEADLINE=400    # seconds for the array and the merge
export BPC_SLURM_DIR="$W/cluster"

[ -f "$CSV" ] || { echo "SKIP: $CSV not present"; exit 77; }
[ -n "$CHAIR" ] || { echo "SKIP: no fixture chair under $FIXTURES/shapetalk"; exit 77; }
mkdir -p "$W"
cleanup() {
  "$HERE/local-cluster.sh" stop
  rm -rf "$W"
}
trap cleanup EXIT

"$HERE/local-cluster.sh" start
rc=$?
if [ $rc -ne 0 ]; then
  echo "SKIP: the local Slurm cluster could not be started (exit $rc; reason above)"
  exit 77
fi
eval "$("$HERE/local-cluster.sh" env)"

# Tiny weights; every uid of the CSV points at the fixture chair (ShapeTalk's layout).
"$TINY" --out "$W/models" --categories chair >/dev/null || { echo "FAIL: make-tiny-weights"; exit 1; }
python3 - "$CSV" "$W/shapetalk/point_clouds/scaled_to_align_rendering" "$CHAIR" <<'EOF' || { echo "FAIL: linking shapes"; exit 1; }
import csv, os, sys
src, root, chair = sys.argv[1:]
for row in csv.DictReader(open(src, newline="")):
    p = os.path.join(root, row["source_uid"] + ".npz")
    os.makedirs(os.path.dirname(p), exist_ok=True)
    if not os.path.exists(p):
        os.symlink(chair, p)
EOF

ARGS="--csv $(printf %q "$CSV") --shapetalk $(printf %q "$W/shapetalk") --models $(printf %q "$W/models") --limit $ROWS --steps 8 --t-r 3 --upsample-steps 4"

# The unsharded reference.
eval "\"$BLENDEDPC\" eval $ARGS --out \"$W/ref\" --quiet" >/dev/null || { echo "FAIL: unsharded eval"; exit 1; }
"$BLENDEDPC" eval --report "$W/ref" --out "$W/ref-report" >/dev/null || { echo "FAIL: unsharded report"; exit 1; }

# The array (3 shards) and its merge job.
export BPC_EVAL_OUT="$W/array" BPC_EVAL_ARGS="$ARGS" BLENDEDPC
mkdir -p "$BPC_EVAL_OUT"
jid="$(sbatch --parsable --array=0-2 --output="$W/array/task-%A_%a.out" "$HERE/eval-array.sbatch")" ||
  { echo "FAIL: sbatch"; exit 1; }
echo "submitted array job $jid"
t0=$SECONDS
while :; do
  # Done when neither the array nor the merge job is queued or running, and the merge has written its report.
  left="$(squeue -h -o %i 2>/dev/null | wc -l)"
  if [ "$left" = 0 ] && [ -f "$W/array/report/report.csv" ]; then break; fi
  if [ "$left" = 0 ] && [ $((SECONDS - t0)) -gt 20 ] && [ ! -f "$W/array/report/report.csv" ]; then
    sleep 3
    [ -f "$W/array/report/report.csv" ] && break
    echo "FAIL: jobs finished without a merged report"
    tail -n 20 "$W"/array/*.out 2>/dev/null
    exit 1
  fi
  if [ $((SECONDS - t0)) -gt $DEADLINE ]; then
    echo "FAIL: timeout after ${DEADLINE}s"; squeue; scancel "$jid" 2>/dev/null
    tail -n 20 "$W"/array/*.out 2>/dev/null
    exit 1
  fi
  sleep 1
done
echo "array + merge done in $((SECONDS - t0)) s"
ls -d "$W"/array/shard-*-of-3 | sed 's/^/  /'

# report.csv: the same lines, labels, counts and values (edits are
# bit-reproducible whatever process or thread count runs them).
python3 - "$W/ref-report/report.csv" "$W/array/report/report.csv" <<'EOF2'
import sys
a = [l.split(",") for l in open(sys.argv[1]).read().splitlines()]
b = [l.split(",") for l in open(sys.argv[2]).read().splitlines()]
bad, worst = [], 0.0
if len(a) != len(b) or any(len(x) != len(y) for x, y in zip(a, b)):
    bad.append("different shapes")
else:
    head = a[0]
    for i, (x, y) in enumerate(zip(a, b)):
        for k, (u, v) in enumerate(zip(x, y)):
            count = i == 0 or k < 5 or head[k].endswith("_n") or u == "" or v == ""
            if count:
                if u != v: bad.append("line %d %s: %s vs %s" % (i, head[k], u, v))
                continue
            d = abs(float(u) - float(v)) / max(abs(float(u)), 1e-6)
            worst = max(worst, d)
            if d > 0: bad.append("line %d %s: %s vs %s" % (i, head[k], u, v))
print("max relative difference %.3e" % worst)
for m in bad: print("DIFF", m)
sys.exit(1 if bad else 0)
EOF2
status=$?
if [ $status = 0 ]; then
  echo "PASS: merged report of 3 Slurm shards equals the unsharded report"
  cat "$W/array/report/report.md"
else
  echo "FAIL: merged report differs from the unsharded run's"
fi
exit $status
