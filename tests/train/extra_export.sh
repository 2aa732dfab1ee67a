#!/usr/bin/env bash
# The shape classifier, upsampler and SDF trainers (scripts/train/train.py cls / upsample / sdf)
# at a few steps on small configs: train, resume (the step count carries on), export.py
# (F16, kinds pointnet-cls / upsampler / pointe-sdf), then check_cpp.py: the C++ engine's
# classifier logits, upsampler forward and whole upsampler sampler stage against PyTorch on
# the exported files (and on a randomized copy of the upsampler). The SDF network is checked
# against the Point-E oracle fixture (sdf/cases.safetensors: upstream's latents and SDF values
# for the fixture's weights), its exported file for its names, kind and config keys (those of
# the fixture's config), and the exact signed distances of the generator's primitives against
# hand-computed cases. Finally a smoke run of evaluate_models.py on the exported files.
# Usage: extra_export.sh BPC_FORWARD   (from the project root)
# Exit 77 (skipped): /usr/bin/python3 lacks torch or numpy.
set -euo pipefail
bpc_forward=$1
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
T=scripts/train/train.py
"$py" $T cls --out "$tmp/run" --steps 2 --batch 4 --cls-points 64,128 --log-every 1
"$py" $T cls --out "$tmp/run" --steps 3 --resume --log-every 1 --bn-recalibrate 2 >"$tmp/log"
grep -q "resuming .* at step 2" "$tmp/log"
grep -q "BatchNorm statistics recalibrated on 2 batches" "$tmp/log"
up=(--width 32 --layers 2 --heads 2 --cond-points 32 --n-points 64 --batch 2)
"$py" $T upsample --out "$tmp/run" --steps 2 "${up[@]}" --log-every 1
"$py" $T upsample --out "$tmp/run" --steps 3 --resume --log-every 1 >"$tmp/log"
grep -q "resuming .* at step 2" "$tmp/log"
sdf=(--width 32 --encoder-layers 1 --decoder-layers 2 --encoder-heads 2 --decoder-heads 4 --n-ctx 64 --sdf-queries 64
     --batch 2)
"$py" $T sdf --out "$tmp/run" --steps 2 "${sdf[@]}" --log-every 1
"$py" $T sdf --out "$tmp/run" --steps 3 --resume --log-every 1 >"$tmp/log"
grep -q "resuming .* at step 2" "$tmp/log"
"$py" scripts/train/export.py --run "$tmp/run" --out "$tmp/models"
"$py" - "$tmp/models" <<'PY'
import json, os, sys
sys.path.insert(0, "scripts/train")
import numpy as np, torch, export as E, furniture as F, model as M
d = sys.argv[1]
for name, kind, steps in ((E.CLS_FILE, "pointnet-cls", 3), (E.UPSAMPLER_FILE, "upsampler", 3),
                          (E.SDF_FILE, "pointe-sdf", 3)):
    t, k, cfg = E.read(os.path.join(d, name))
    assert k == kind and cfg["trained_steps"] == steps, (name, k, cfg.get("trained_steps"))
    assert all(v.dtype == np.float32 or v.dtype.kind != "f" for v in t.values())
t, _, cfg = E.read(os.path.join(d, E.CLS_FILE))
assert cfg["class_names"] == ["chair", "table", "lamp"] and cfg["n_classes"] == 3, cfg
t, _, cfg = E.read(os.path.join(d, E.UPSAMPLER_FILE))
names = list(t)
assert names[:2] == ["channel_scales", "channel_biases"], names[:3]  # upstream's state_dict order
assert t["channel_scales"].tolist() == np.float32(M.UPSAMPLE_CHANNEL_SCALES).astype(np.float16).astype(np.float32).tolist()
assert (cfg["n_points"], cfg["cond_points"], cfg["width"], cfg["layers"]) == (64, 32, 32, 2), cfg
# The SDF file: the fixture's tensor names for its sizes and its config keys.
fx = json.load(open(os.path.join(os.environ.get("BLENDEDPC_FIXTURES", "../shared/fixtures"), "sdf", "fixture.json"))) \
    if os.path.isdir(os.environ.get("BLENDEDPC_FIXTURES", "../shared/fixtures")) else None
t, _, cfg = E.read(os.path.join(d, E.SDF_FILE))
if fx:
    for key in ("width", "encoder_layers", "encoder_heads", "decoder_layers", "decoder_heads", "n_ctx", "init_scale", "name"):
        assert key in cfg, key
    assert cfg["name"] == fx["config"]["name"]
    ft, _ = E._convert_module().read_safetensors(os.path.join(os.environ.get("BLENDEDPC_FIXTURES", "../shared/fixtures"),
                                                               "sdf", "model.safetensors"))
    def shape_free(n):  # the fixture has 2 encoder layers: compare the names of layer 0 and the rest
        return n.replace("encoder.resblocks.1.", "encoder.resblocks.0.")
    assert {shape_free(n) for n in ft} >= {shape_free(n) for n in t}, sorted(set(t) - set(ft))
    assert {n for n in ft if "encoder.resblocks" not in n} == {n for n in t if "encoder.resblocks" not in n}
print("exported kinds, configs and names: ok")
PY
"$py" scripts/train/check_cpp.py --models "$tmp/models" --bpc-forward "$bpc_forward" --randomized --upsample-steps 6
fixtures=${BLENDEDPC_FIXTURES:-../shared/fixtures}
if [ -f "$fixtures/sdf/cases.safetensors" ]; then
  "$py" - "$fixtures/sdf" <<'PY'
import os, sys
sys.path.insert(0, "scripts/train")
import json, numpy as np, torch, export as E, model as M
d = sys.argv[1]
c = json.load(open(os.path.join(d, "fixture.json")))["config"]
t, _, _ = E.read(os.path.join(d, "model.safetensors"))
net = E.load_into(M.sdf_from_config(c), t).double()
cases, _ = E._convert_module().read_safetensors(os.path.join(d, "cases.safetensors"))
with torch.no_grad():
    lat = net.encode(torch.from_numpy(cases["clouds"]).double())
    sdf = net.predict(torch.from_numpy(cases["queries"]).double(), lat).numpy()
e1, e2 = np.abs(lat.numpy() - cases["latents"]).max(), np.abs(sdf - cases["sdf"]).max()
print("sdf model vs the Point-E fixture: latents max|d| %.3g, sdf max|d| %.3g" % (e1, e2))
assert e1 < 1e-4 * max(1, np.abs(cases["latents"]).max()) and e2 < 1e-4, (e1, e2)
PY
else
  echo "note: $fixtures/sdf absent: the SDF network is not checked against upstream"
fi
# Signed distances of the primitives, hand-computed: a unit box, a closed cylinder, an open one
# (a shell of SHELL_HALF_THICKNESS), a sphere and a dome cap.
"$py" - <<'PY'
import math, sys
sys.path.insert(0, "scripts/train")
import numpy as np, furniture as F
q = np.array([[0, 0, 0], [2, 0, 0], [2, 2, 0], [0.5, 0, 0]], float)
assert np.allclose(F.box_sdf(F.Box([0, 0, 0], [1, 1, 1]), q), [-1, 1, math.sqrt(2), -0.5])
cyl = F.Frustum([0, 0, 0], [0, 2, 0], 1.0)
d, solid = F.frustum_distance(cyl, np.array([[0, 1, 0], [3, 1, 0], [0, 5, 0], [2, 3, 0], [0, 0.25, 0]], float))
assert solid and np.allclose(d, [-1, 2, 3, math.sqrt(2), -0.25]), d
open_ = F.Frustum([0, 0, 0], [0, 2, 0], 1.0, cap0=False, cap1=False)
d, solid = F.frustum_distance(open_, np.array([[0, 1, 0], [0, 3, 0], [0.5, 1, 0]], float))
assert not solid and np.allclose(d, [1, math.sqrt(2), 0.5]), d
d, solid = F.cap_distance(F.Sphere([0, 0, 0], 1.0), np.array([[0, 0, 0], [0, 3, 0]], float))
assert solid and np.allclose(d, [-1, 2])
dome = F.Cap([0, 0, 0], 1.0, 0.0)  # the upper hemisphere shell
d, solid = F.cap_distance(dome, np.array([[0, 2, 0], [0, 0, 0], [0, -1, 0], [2, 0, 0]], float))
assert not solid and np.allclose(d, [1, 1, math.sqrt(2), 1]), d
s = F.Shape("lamp", {}, [(open_, "shade")])
assert np.allclose(F.shape_sdf(s, np.array([[1.0, 1, 0]]), 0.5), [-F.SHELL_HALF_THICKNESS])
print("primitive signed distances: ok")
PY
"$py" scripts/train/evaluate_models.py cls --models "$tmp/models" --shapes 3 --meshes /nonexistent
"$py" scripts/train/evaluate_models.py upsample --models "$tmp/models" --shapes 1 --steps 3 >"$tmp/log"
grep -q "base points kept in 1 of 1" "$tmp/log"
"$py" scripts/train/evaluate_models.py sdf --models "$tmp/models" --shapes 1 --grid 12
echo "extra_export: ok"
