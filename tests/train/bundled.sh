#!/usr/bin/env bash
# The bundled default models (data/models/, trained by scripts/train):
# every file is there, under 4 MiB and of the kind its name says; the C++ engine
# runs them as PyTorch does (check_cpp.py: forwards, tokenizer, segmenters, whole
# blended edits of the three categories); and the demo's edit, a real Sweet Home 3D
# chair sampled to chair.ply, `blendedpc edit --in chair.ply --prompt "shorter legs"` with no
# other flag, finds them by default and writes its
# outputs (the base points, plus the upsampler's when one is bundled; the point counts
# from the files). The shape classifier (and an upsampler or SDF model when bundled) is
# checked the same way (present, under 4 MiB, of its kind; C++ as in PyTorch). What the edit looks like is judged by
# scripts/train/evaluate.py, not here.
# Usage: bundled.sh BPC_FORWARD BLENDEDPC   (from the project root)
# Exit 77 (skipped): /usr/bin/python3 lacks torch or numpy.
set -euo pipefail
bpc_forward=$1
blendedpc=$2
models=data/models
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
"$py" - "$models" <<'PY'
import os, sys
sys.path.insert(0, "scripts/train")
import export as E, furniture as F
d = sys.argv[1]
want = {"clip-vit-l14-text.safetensors": "clip-text", E.CLS_FILE: "pointnet-cls"}
# The upsampler and the SDF model are bundled only once they pass their acceptance (model card);
# when present they are checked the same way.
for name, kind in ((E.UPSAMPLER_FILE, "upsampler"), (E.SDF_FILE, "pointe-sdf")):
    if os.path.exists(os.path.join(d, name)):
        want[name] = kind
for c in F.CATEGORIES:
    want["inpaint-e-%s.safetensors" % c] = "inpaint-e"
    want["pointnet-seg-%s.safetensors" % c] = "pointnet-seg"
for name, kind in sorted(want.items()):
    p = os.path.join(d, name)
    assert os.path.isfile(p), "bundled model missing: %s" % p
    size = os.path.getsize(p)
    assert size <= E.LIMIT, "%s: %d bytes, over 4 MiB" % (p, size)
    _, k, cfg = E.read(p)
    assert k == kind, (p, k, kind)
    print("%-32s %-12s %9s bytes  %s" % (name, k, format(size, ","),
                                         "step %s" % cfg.get("trained_steps", "?")))
PY
"$py" scripts/train/check_cpp.py --models "$models" --bpc-forward "$bpc_forward" --blendedpc "$blendedpc" \
  --edit-steps 8
chair="${BLENDEDPC_REALDATA:-../shared/realdata}"/sweethome3d/chairs/BlendSwap-CC-0__chair2/chair2.obj
if [ ! -f "$chair" ]; then
  echo "note: $chair absent (../shared/realdata): the default-models edit of a real chair is not run"
  exit 0
fi
# The command the tool is known by, verbatim, on the real chair sampled to chair.ply (area-weighted,
# numpy): no --models, no --category (the file name decides), no --no-upsample.
mkdir -p "$tmp/hl"
"$py" - "$chair" "$tmp/hl/chair.ply" <<'PY'
import sys, numpy as np
v, f = [], []
for line in open(sys.argv[1], encoding="utf-8", errors="replace"):
    t = line.split()
    if not t: continue
    if t[0] == "v": v.append([float(x) for x in t[1:4]])
    elif t[0] == "f":
        idx = [int(x.split("/")[0]) for x in t[1:]]
        idx = [i - 1 if i > 0 else len(v) + i for i in idx]
        f += [[idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1)]
v, f = np.asarray(v, np.float64), np.asarray(f)
a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
rng = np.random.default_rng(0)
t = rng.choice(len(f), 20000, p=area / area.sum())
r1, r2 = np.sqrt(rng.random(20000))[:, None], rng.random(20000)[:, None]
p = (1 - r1) * a[t] + r1 * (1 - r2) * b[t] + r1 * r2 * c[t]
with open(sys.argv[2], "wb") as fh:
    fh.write(b"ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty float x\nproperty float y\n"
             b"property float z\nend_header\n" % len(p))
    fh.write(p.astype("<f4").tobytes())
PY
(cd "$tmp/hl" && env -u BLENDEDPC_MODELS "$blendedpc" edit --in chair.ply --prompt "shorter legs" > log.txt 2>&1) ||
  { cat "$tmp/hl/log.txt"; echo "FAIL: blendedpc edit --in chair.ply --prompt \"shorter legs\""; exit 1; }
cat "$tmp/hl/log.txt"
"$py" - "$tmp/hl/blendedpc-out/chair-shorter-legs" "$(cd "$models" && pwd)" <<'PY'
import json, os, sys
sys.path.insert(0, "scripts/train")
import export as E
out, models = sys.argv[1], sys.argv[2]
n_points = E.read(os.path.join(models, "inpaint-e-chair.safetensors"))[2]["n_points"]
meta = json.load(open(os.path.join(out, "metadata.json")))
f = meta["models"]["inpaint_e"]["file"]
assert os.path.dirname(os.path.realpath(f)) == os.path.realpath(models), (f, models)
assert meta["category"] == "chair" and meta["category_rule"].startswith("the path"), meta["category_rule"]
assert meta["part"] == "leg", meta["part"]
with open(os.path.join(out, "output.ply"), "rb") as fh:
    head = fh.read(400).split(b"end_header")[0].decode("ascii", "replace")
n = int([l for l in head.splitlines() if l.startswith("element vertex")][0].split()[-1])
up = os.path.join(models, E.UPSAMPLER_FILE)
want = n_points + (E.read(up)[2]["n_points"] if os.path.exists(up) else 0)
assert meta["upsampled"] == os.path.exists(up), meta
assert n == want, (n, want)  # the base points, plus the upsampler's when the folder has one
print("default models %s: edited %s, %d output points" % (models, meta["part"], n))
PY
# A file name that names no category: the bundled classifier decides, and says so.
cp "$tmp/hl/chair.ply" "$tmp/hl/shape.ply"
(cd "$tmp/hl" && env -u BLENDEDPC_MODELS "$blendedpc" edit --in shape.ply --prompt "shorter legs" --steps 8 --t-r 3 \
   --out shape-out > log2.txt 2>&1) || { cat "$tmp/hl/log2.txt"; echo "FAIL: classifier run"; exit 1; }
grep -q "category: chair (from the shape classifier pointnet-cls-furniture.safetensors" "$tmp/hl/log2.txt" ||
  { cat "$tmp/hl/log2.txt"; echo "FAIL: the classifier did not call the real chair a chair"; exit 1; }
echo "classifier: $(grep '^category:' "$tmp/hl/log2.txt")"
