#!/usr/bin/env bash
# The demo-model pipeline (scripts/train) end to end at a few steps:
# the generator's self-checks, train.py (Inpaint-E + text tower with the
# auxiliary text loss, resumed once with bf16 compute and reweighted attributes, then stopped by SIGTERM;
# the three segmenters), export.py, check_cpp.py (the exported files run the
# same networks in the C++ engine as in PyTorch: tokenizer ids, forwards,
# segmenter labels, a whole blended edit), then a smoke run of evaluate.py.
# Usage: train_export.sh BPC_FORWARD BLENDEDPC   (from the project root)
# Exit 77 (skipped): /usr/bin/python3 lacks torch or numpy.
set -euo pipefail
bpc_forward=$1
blendedpc=$2
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
expect_refusal() {  # expect_refusal MESSAGE ARGS...: train.py ARGS fails, saying MESSAGE
  local msg=$1; shift
  if "$py" scripts/train/train.py "$@" >"$tmp/bad.log" 2>&1; then echo "train.py accepted $*"; exit 1; fi
  grep -qF -- "$msg" "$tmp/bad.log" || { cat "$tmp/bad.log"; exit 1; }
}
"$py" scripts/train/furniture.py check
"$py" scripts/train/train.py inpaint --out "$tmp/run" --steps 2 --text-aux 0.1 --log-every 1
"$py" scripts/train/train.py inpaint --out "$tmp/run" --resume --steps 3 --log-every 1 --compute bf16 \
  --attributes all,seat_thickness,seat_thickness --small-t 0.25 --kept-final 0.5 --kept-final-n 2
"$py" - "$tmp/run/config.json" <<'PY'
import json, sys
ch = {c["key"]: c for c in json.load(open(sys.argv[1]))["changes"]}
assert ch["compute"]["new"] == "bf16" and ch["small_t"]["new"] == 0.25 and ch["attributes"]["new"] == "all,seat_thickness,seat_thickness", ch
assert ch["kept_final"]["new"] == 0.5 and ch["kept_final_n"]["new"] == 2, ch
PY
# An unknown attribute is refused by name, before any step.
expect_refusal "unknown attribute 'seat'" inpaint --out "$tmp/run" --resume --steps 9 --attributes all,seat
# --small-t: that share of every batch's t below --small-t-max, all t distinct (as BlendedPC's finetune.py), and
# the batches with it off are the stream's as before; a range too small for it is refused.
"$py" - <<'PY'
import sys
sys.path.insert(0, "scripts/train")
import numpy as np, train as T
cfg = dict(T.default_config(), batch=16)
for step in range(200):
    rs = T.F.rng_for(0, step, T.STREAM_STEP)
    rs.uniform()
    base = rs.choice(1024, size=16, replace=False)
    assert (T.small_timesteps(base, None, cfg) == base).all()  # off: no draw, same t
    t = T.small_timesteps(base, T.F.rng_for(0, step, 99), dict(cfg, small_t=0.25, small_t_max=8))
    assert len(set(t.tolist())) == 16 and (t[:4] < 8).all() and (t[4:] >= 8).all(), t
PY
expect_refusal "--small-t-max: between 8 and" inpaint --out "$tmp/run" --resume --steps 9 --small-t 0.5 --small-t-max 4
# --kept-final: its side batch is drawn after everything else (off, and on COPY steps, the
# batches are the stream's as before); the term is the CFG-3 x0 error on the kept points only,
# in units of sigma(t=0): checked against networks whose predictions are known.
"$py" - <<'PY'
import sys
sys.path.insert(0, "scripts/train")
import numpy as np, torch, bpe, model as M, train as T
cfg = dict(T.default_config(), batch=4, points=64, dense=512)
tok = bpe.Tokenizer(bpe.learn_merges(T.F.prompt_corpus(), 50))
src = T.PairSource(cfg)
on = dict(cfg, kept_final=1.0, kept_final_n=3)
seen = set()
for step in range(40):
    a, b = T.make_batch(src, tok, step, cfg), T.make_batch(src, tok, step, on)
    assert "kf_u" not in a and ("kf_u" in b) == (not b["copy"]), step
    for k in a:
        assert np.array_equal(np.asarray(a[k]), np.asarray(b[k])), (step, k)
    seen.add(bool(b["copy"]))
    if not b["copy"]:
        assert b["kf_u"].shape == (3,) and b["kf_noise"].shape == (3, 6, 64)
        bt = b
assert seen == {True, False}, seen
spread = dict(on, kept_final_tmax=8)  # t over [0, 8): drawn after the rest too
ts = set()
for step in range(40):
    a, b = T.make_batch(src, tok, step, on), T.make_batch(src, tok, step, spread)
    for k in a:
        if k != "kf_t":
            assert np.array_equal(np.asarray(a[k]), np.asarray(b[k])), (step, k)
    if "kf_t" in b:
        assert (a["kf_t"] == 0).all() and ((b["kf_t"] >= 0) & (b["kf_t"] < 8)).all()
        ts |= set(b["kf_t"].tolist())
        bt8 = b
assert len(ts) > 4 and max(ts) > 0, ts
diff = M.Diffusion(1024)
ac0 = diff.np["ac"][0]
s0 = float(np.sqrt(1 / ac0 - 1))
x0 = torch.from_numpy(T.scaled(bt["x0"]))
g = torch.from_numpy(bt["guidance"])
tv = torch.nn.functional.normalize(torch.randn(4, 768), dim=-1)
kept = g[:3, 3] < 127.5
assert 0 < int(kept.sum()) < kept.numel()

def net_giving(dc, du, t_expected=None):
    """A network whose x0 prediction is the target + dc (conditional) or + du (unconditional)."""
    def net(xv, t, emb, guid):
        assert torch.equal(t[:3], t[3:]) and torch.equal(guid[:3], g[:3]) and torch.equal(guid[3:], g[:3])
        assert (t[:3].numpy() == (0 if t_expected is None else t_expected)).all()
        want = torch.cat([x0[:3] + dc, x0[:3] + du])
        assert emb[:3].norm(dim=-1).min() > 0.5 and float(emb[3:].abs().max()) == 0.0
        ac = torch.from_numpy(diff.np["ac"][t.numpy()].astype(np.float32))[:, None, None]
        eps = (xv / ac.sqrt() - want) / (1 / ac - 1).sqrt()
        return torch.cat([eps, torch.zeros_like(xv)], dim=1)
    return net

L = lambda net, b=bt: float(T.kept_final_loss(net, diff, x0, g, tv, b, "cpu"))
z = torch.zeros_like(x0[:3])
assert L(net_giving(z, z)) < 1e-6, L(net_giving(z, z))
d = torch.zeros_like(z); d[:, 0] = 0.5 * s0  # the conditional off by s0/2 in x: CFG 3 makes it 1.5 s0
assert abs(L(net_giving(d, z)) - 1.5 ** 2 / 3) < 1e-3, L(net_giving(d, z))
assert abs(L(net_giving(z, d)) - 1.0 ** 2 / 3) < 1e-3, L(net_giving(z, d))  # u + 3(c - u) = -2d
far = torch.zeros_like(z); far[:, :3] = torch.where(kept[:, None, :].expand(-1, 3, -1), 0.0, 0.3)
assert L(net_giving(far, z)) < 1e-6, "the masked part's error must not count"
assert L(net_giving(z, z, bt8["kf_t"]), bt8) < 1e-6  # at t > 0 too: the right t, exact -> 0
s_t = torch.from_numpy(np.sqrt(1 / diff.np["ac"][bt8["kf_t"]] - 1).astype(np.float32))[:, None, None]
assert abs(L(net_giving(d * s_t / s0, z, bt8["kf_t"]), bt8) - 1.5 ** 2 / 3) < 1e-3  # in units of sigma(t)
# eps = 0 leaves x0 = x / sqrt(abar_0) (x the VP state): the loss is the state's own error
class Identity:
    def __call__(self, xv, t, emb, guid):
        self.xv = xv[:3]
        return torch.zeros(xv.shape[0], 12, xv.shape[2])
ident = Identity()
got = L(ident)
e = ((np.sqrt(1 / ac0) * ident.xv[:, :3] - x0[:3, :3]) / s0) ** 2
want = float((e.sum(1) * kept).sum() / (3 * kept.sum()))
assert abs(got - want) < 1e-6 * max(1.0, want), (got, want)
# target "uncond": the error is CFG's extrapolation (scale - 1)(c - u) alone, u detached
Lu = lambda net, b=bt: T.kept_final_loss(net, diff, x0, g, tv, b, "cpu", "uncond")
assert float(Lu(net_giving(z, z))) < 1e-6
assert abs(float(Lu(net_giving(d, z))) - 1.5 ** 2 / 3) < 1e-3  # 3 (c - u) = 1.5 s0
assert abs(float(Lu(net_giving(z, d))) - 1.5 ** 2 / 3) < 1e-3  # c - u = -d: the same
assert float(Lu(net_giving(d, d))) < 1e-6, "c = u: nothing to extrapolate, whatever the target"
assert float(Lu(net_giving(far, z))) < 1e-6, "the masked part's error must not count"
class Halves(torch.nn.Module):
    """eps = a (first, conditional half) or b (second, unconditional half): which branch gets a gradient."""
    def __init__(self):
        super().__init__()
        self.a, self.b = torch.nn.Parameter(torch.tensor(0.3)), torch.nn.Parameter(torch.tensor(-0.2))
    def forward(self, xv, t, emb, guid):
        e = torch.cat([self.a.expand_as(xv[:3]), self.b.expand_as(xv[3:])])
        return torch.cat([e, torch.zeros_like(xv)], dim=1)
h = Halves()
Lu(h).backward()
assert h.b.grad is None or float(h.b.grad.abs()) == 0.0, "uncond: the unconditional branch is the fixed target"
assert float(h.a.grad.abs()) > 0
h2 = Halves()
L2 = T.kept_final_loss(h2, diff, x0, g, tv, bt, "cpu")
L2.backward()
assert float(h2.b.grad.abs()) > 0, "truth: both branches learn"
print("kept_final: batches and loss as specified")
PY
expect_refusal "--kept-final: a weight >= 0" inpaint --out "$tmp/run" --resume --steps 9 --kept-final -1
expect_refusal "--kept-final-target: one of truth, uncond, not 'guess'" inpaint --out "$tmp/run" --resume --steps 9 --kept-final-target guess
# --zero-conv-tie equivariant: from the step it is switched on, every zero_conv of the weights
# and of the EMA treats the point tokens alike (it commutes with any permutation of them), and
# tie_zero_conv is the orthogonal projection onto those maps.
cp "$tmp/run/ckpt.pt" "$tmp/untied.pt"
"$py" scripts/train/train.py inpaint --out "$tmp/run" --resume --steps 5 --log-every 1 --zero-conv-tie equivariant
"$py" - "$tmp/untied.pt" "$tmp/run/ckpt.pt" "$tmp/run/config.json" <<'PY'
import json, sys
sys.path.insert(0, "scripts/train")
import torch, model as M
def worst(sd):  # the largest change any zero_conv makes when the point tokens are permuted
    g = torch.Generator().manual_seed(0)
    out = 0.0
    for k in sd:
        if k.endswith("zero_conv.weight"):
            W, b = sd[k][:, :, 0], sd[k[:-6] + "bias"]
            P = torch.cat([torch.arange(2), 2 + torch.randperm(W.shape[0] - 2, generator=g)])
            out = max(out, float((W[P][:, P] - W).abs().max()), float((b[P] - b).abs().max()))
    return out
before, after = torch.load(sys.argv[1]), torch.load(sys.argv[2])
assert worst(before["model"]) > 0 and worst(before["ema"][0]) > 0, "the untied run's convs must differ by index"
assert after["step"] == 5 and worst(after["model"]) == 0 and worst(after["ema"][0]) == 0
assert {c["key"]: c["new"] for c in json.load(open(sys.argv[3]))["changes"]}["zero_conv_tie"] == "equivariant"
g = torch.Generator().manual_seed(1)
W, b, V, c = (torch.randn(s, generator=g, dtype=torch.float64) for s in ((10, 10, 1), (10,), (10, 10, 1), (10,)))
PW, Pb, PV, Pc = W.clone(), b.clone(), V.clone(), c.clone()
M.tie_zero_conv(PW, Pb)
M.tie_zero_conv(PV, Pc)
assert worst({"x.weight": PW, "x.bias": Pb}) < 1e-12
inner = float(((W - PW) * PV).sum() + ((b - Pb) * Pc).sum())  # the residual is orthogonal to the subspace
assert abs(inner) < 1e-9, inner
QW, Qb = PW.clone(), Pb.clone()
M.tie_zero_conv(QW, Qb)
assert torch.allclose(QW, PW) and torch.allclose(Qb, Pb)  # idempotent
assert torch.equal(PW[:2, :2], W[:2, :2]) and torch.equal(Pb[:2], b[:2])  # text and time entries free
print("--zero-conv-tie: tied from step 5 (weights and EMA); the projection is orthogonal and idempotent")
PY
expect_refusal "--zero-conv-tie: one of none, equivariant, not 'full'" inpaint --out "$tmp/run" --resume --steps 9 --zero-conv-tie full
# SIGTERM ends a run after its current step, with a final checkpoint.
"$py" scripts/train/train.py inpaint --out "$tmp/run" --resume --minutes 5 --log-every 1 >"$tmp/term.log" 2>&1 &
pid=$!
for _ in $(seq 600); do grep -q '^step' "$tmp/term.log" && break; sleep 0.1; done
kill -TERM "$pid"
wait "$pid"
"$py" -c "import sys, torch; s = torch.load(sys.argv[1])['step']; sys.exit(0 if s >= 4 else 'SIGTERM: checkpoint at step %d' % s)" \
  "$tmp/run/ckpt.pt"
for c in chair table lamp; do
  "$py" scripts/train/train.py seg --category "$c" --out "$tmp/run" --steps 2
done
"$py" scripts/train/export.py --run "$tmp/run" --out "$tmp/models"
# --init: a new run from the exported files (what a later session has when only the bundled
# models survive). It takes the run's training options from them; with no steps to take, its
# export holds exactly the files' tensors; its first step continues the step count with the
# learning rate warming up again.
s0=$("$py" -c "import sys, torch; print(torch.load(sys.argv[1])['step'])" "$tmp/run/ckpt.pt")
"$py" scripts/train/train.py inpaint --out "$tmp/init" --init "$tmp/models" --steps "$s0"
for c in chair table lamp; do
  "$py" scripts/train/train.py seg --category "$c" --out "$tmp/init" --init "$tmp/models" --steps 2
done
"$py" scripts/train/export.py --run "$tmp/init" --out "$tmp/models-init"
"$py" scripts/train/train.py inpaint --out "$tmp/init" --resume --steps $((s0 + 2)) --log-every 1
"$py" - "$tmp/models" "$tmp/models-init" "$tmp/init/log.jsonl" "$s0" <<'PY'
import json, os, sys
sys.path.insert(0, "scripts/train")
import numpy as np, export as E, train as T
a, b, log, s0 = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
for f in sorted(os.listdir(a)):
    ta, ka, ca = E.read(os.path.join(a, f))
    tb, kb, cb = E.read(os.path.join(b, f))
    assert ka == kb and list(ta) == list(tb), f
    for k in ta:
        assert ta[k].dtype == tb[k].dtype and np.array_equal(ta[k], tb[k]), (f, k)
    assert ca.get("trained_steps") == cb.get("trained_steps"), (f, ca.get("trained_steps"), cb.get("trained_steps"))
cfg = json.load(open(os.path.join(os.path.dirname(log), "config.json")))
assert cfg["init"]["step"] == s0 and cfg["text_aux"] == 0.1 and cfg["compute"] == "bf16", cfg  # the run's options
recs = [json.loads(l) for l in open(log)]
assert [r["step"] for r in recs] == [s0 + 1, s0 + 2], recs
lr = T.default_config()["lr"]
assert abs(recs[0]["lr"] - lr / 200) < 1e-12 and abs(recs[1]["lr"] - 2 * lr / 200) < 1e-12, recs
print("--init: %d files carried over exactly; steps %d, %d at lr %.2e, %.2e" % (len(os.listdir(a)), s0 + 1, s0 + 2,
                                                                          recs[0]["lr"], recs[1]["lr"]))
PY
# --init is refused where it cannot apply, by name.
expect_refusal "has a checkpoint, which --resume continues" inpaint --out "$tmp/init" --resume --init "$tmp/models" --steps 99
expect_refusal "has a checkpoint, which --resume continues" seg --category lamp --out "$tmp/init" --resume --init "$tmp/models" --steps 99
expect_refusal "--width 64 contradicts the files' 128" inpaint --out "$tmp/init2" --init "$tmp/models" --width 64 --steps 99
expect_refusal "no inpaint-e-chair.safetensors (a folder written by export.py)" inpaint --out "$tmp/init2" --init "$tmp/eval-none" --steps 99
"$py" scripts/train/check_cpp.py --models "$tmp/models" --bpc-forward "$bpc_forward" --randomized \
  --blendedpc "$blendedpc" --edit-steps 8
# The acceptance evaluation runs end to end on the exported files (a smoke run:
# one shape, 4 steps; the figures of a 5-step model mean nothing).
"$py" scripts/train/evaluate.py --models "$tmp/models" --out "$tmp/eval" --engine cpp --blendedpc "$blendedpc" \
  --shapes 2 --steps 4 --t-r 2 --attributes chair_leg_length,shade_size --seg-shapes 1 --render 1
"$py" - "$tmp/eval/eval.json" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
rows = j["summary"]["cpp"]["edits"]
assert len(rows) == 4 and all(r["n"] == 2 for r in rows), rows
assert len(j["cases"]) == 8 and len(j["renders"]) == 4, (len(j["cases"]), j["renders"])
assert set(j["segmentation"]) == {"chair", "table", "lamp"}, j["segmentation"]
PY
# A case depends on --seed, --shapes and its attribute only: the same attribute listed alone
# (its index in the list changes from 1 to 0) gives the same shapes, noise and figures.
"$py" scripts/train/evaluate.py --models "$tmp/models" --out "$tmp/eval1" --engine cpp --blendedpc "$blendedpc" \
  --shapes 2 --steps 4 --t-r 2 --attributes shade_size --seg-shapes 0
"$py" - "$tmp/eval/eval.json" "$tmp/eval1/eval.json" <<'PY'
import json, sys
key = lambda c: (c["attribute"], c["direction"], c["shape"])
full = {key(c): c["cpp"] for c in json.load(open(sys.argv[1]))["cases"]}
sub = json.load(open(sys.argv[2]))["cases"]
assert len(sub) == 4 and all(c["attribute"] == "shade_size" for c in sub), sub
for c in sub:
    assert c["cpp"] == full[key(c)], (key(c), c["cpp"], full[key(c)])
PY
# --shapes 0: segmentation only, no edit cases.
"$py" scripts/train/evaluate.py --models "$tmp/models" --out "$tmp/eval0" --engine cpp --blendedpc "$blendedpc" \
  --shapes 0 --seg-shapes 1
"$py" -c "import json, sys; j = json.load(open(sys.argv[1])); assert not j['cases'] and not j['summary'] \
  and set(j['segmentation']) == {'chair', 'table', 'lamp'}, j" "$tmp/eval0/eval.json"
# The acceptance table on hand-made rows: attribute "a" passes both ways (one shape of each
# direction overshoots: counted in "over", not a failure); "b" has 8/10 at >= 50 % one way and,
# the other way, its kept region 5e-5 worse than the COPY's on every shape: the paired rule
# mean(d) <= 2 SE(d) + 0.02 mean(COPY kept) allows 4e-5 here (no spread), so it fails both.
"$py" - <<'PY'
import sys, types
sys.path.insert(0, "scripts/train")
import evaluate as V
def row(frac, kept, copy_kept):
    return dict(fraction=frac, right=frac > 0, half=frac >= 0.5, kept_chamfer=kept,
                copy_kept_chamfer=copy_kept, copy_chamfer=0.003)
cases = []
for attr in ("a", "b"):
    for d in (-1, 1):
        for i in range(10):
            frac = 2.5 if i == 0 and attr == "a" else (0.3 if attr == "b" and d < 0 and i < 2 else 1.0)
            kept = 0.00205 if attr == "b" and d > 0 else 0.0019
            cases.append(dict(attr=attr, dir=d, cat="chair", prompt="p", src=[[0.1 * i, 0, 0]],
                              cpp=row(frac, kept, 0.002)))
s = V.summarize(cases, "cpp", types.SimpleNamespace(attributes=["a", "b"], shapes=10))
got = {(r["attribute"], r["direction"]): (r["half"], r["over"], r["passed"]) for r in s["edits"]}
assert got == {("a", -1): (10, 1, True), ("a", 1): (10, 1, True), ("b", -1): (8, 0, False),
               ("b", 1): (10, 0, False)}, got
assert s["pairs_both_ways"] == ["a"] and s["pairs_pass"] is False, s
print("evaluate.summarize: rows and pair count as constructed")
PY
