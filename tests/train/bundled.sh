#!/usr/bin/env bash
# The bundled default models (data/models/, trained by scripts/train, issue 9):
# every file is there, under 4 MiB and of the kind its name says; the C++ engine
# runs them as PyTorch does (check_cpp.py: forwards, tokenizer, segmenters, whole
# blended edits of the three categories); and the demo's edit, a real Sweet Home 3D
# chair with "shorter legs" and no --models, finds them by default and writes its
# outputs; with the bundled upsampler it writes the base points plus the upsampler's (the point
# counts from the files). The shape classifier, upsampler and SDF model are checked the same way
# (present, under 4 MiB, of their kind; classifier logits and the upsampler's forward and
# sampler in C++ as in PyTorch). What the edit looks like is judged by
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
want = {"clip-vit-l14-text.safetensors": "clip-text", E.CLS_FILE: "pointnet-cls", E.UPSAMPLER_FILE: "upsampler",
        E.SDF_FILE: "pointe-sdf"}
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
chair=../shared/realdata/sweethome3d/chairs/BlendSwap-CC-0__chair2/chair2.obj
if [ ! -f "$chair" ]; then
  echo "note: $chair absent (../shared/realdata): the default-models edit of a real chair is not run"
  exit 0
fi
env -u BLENDEDPC_MODELS "$blendedpc" edit --quiet --in "$chair" --category chair --prompt "shorter legs" \
  --no-upsample --out "$tmp/edit"
"$py" - "$tmp/edit" "$(cd "$models" && pwd)" <<'PY'
import json, os, sys
sys.path.insert(0, "scripts/train")
import export as E
out, models = sys.argv[1], sys.argv[2]
n_points = E.read(os.path.join(models, "inpaint-e-chair.safetensors"))[2]["n_points"]
meta = json.load(open(os.path.join(out, "metadata.json")))
f = meta["models"]["inpaint_e"]["file"]
assert os.path.dirname(os.path.realpath(f)) == os.path.realpath(models), (f, models)
assert meta["part"] == "leg", meta["part"]
with open(os.path.join(out, "output.ply"), "rb") as fh:
    head = fh.read(400).split(b"end_header")[0].decode("ascii", "replace")
n = int([l for l in head.splitlines() if l.startswith("element vertex")][0].split()[-1])
assert n == n_points, (n, n_points)  # --no-upsample: the model's own point count
print("default models %s: edited %s, %d output points" % (models, meta["part"], n))
PY
# The same edit with the bundled upsampler: base points + the upsampler's new ones.
env -u BLENDEDPC_MODELS "$blendedpc" edit --quiet --in "$chair" --category chair --prompt "shorter legs" \
  --out "$tmp/edit-up"
"$py" - "$tmp/edit-up" "$(cd "$models" && pwd)" <<'PY'
import json, os, sys
sys.path.insert(0, "scripts/train")
import export as E
out, models = sys.argv[1], sys.argv[2]
base = E.read(os.path.join(models, "inpaint-e-chair.safetensors"))[2]["n_points"]
ucfg = E.read(os.path.join(models, E.UPSAMPLER_FILE))[2]
assert ucfg["cond_points"] == base, (ucfg["cond_points"], base)
meta = json.load(open(os.path.join(out, "metadata.json")))
assert os.path.dirname(os.path.realpath(meta["models"]["upsampler"]["file"])) == os.path.realpath(models), meta["models"]
with open(os.path.join(out, "output.ply"), "rb") as fh:
    head = fh.read(400).split(b"end_header")[0].decode("ascii", "replace")
n = int([l for l in head.splitlines() if l.startswith("element vertex")][0].split()[-1])
assert n == base + ucfg["n_points"], (n, base, ucfg["n_points"])
print("default models with the upsampler: %d output points (%d base + %d)" % (n, base, ucfg["n_points"]))
PY
