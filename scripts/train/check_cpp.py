#!/usr/bin/python3
"""The exported files run the same network in PyTorch and in the C++ engine.

  check_cpp.py --models DIR --bpc-forward build-train/tools/bpc-forward/bpc-forward
               [--category chair] [--randomized] [--keep]

For the files in DIR (export.py's output):
  inpaint-e   PyTorch InpaintE holding the file's weights (F16 widened to float32)
              vs bpc-forward's cached and uncached guided forward, on random x_t,
              t, text vectors and guidance with a masked part (0,0,0,255,255,255);
  clip-text   the Python tokenizer (bpe.py) vs the engine's tokenizer on the
              merges embedded in the file, for every prompt of the corpus plus
              a few edge cases (ids must be equal), and the text vectors;
  pointnet-seg  log-probabilities and labels on a generated shape;
  upsampler   the forward (random x_t, t, a generated base cloud) and the whole sampler stage
              (model.upsample_sample vs bpc-forward upsampler-sample on the same x_T);
  pointnet-cls  logits of generated shapes of every category (and the predicted classes);
Each check runs when its file is in DIR.
--randomized also writes a copy of the Inpaint-E file whose every tensor is
replaced by random values of a realistic scale (a barely-trained model has a
near-zero output_proj and an identity zero_conv, which would hide layout
mistakes) and checks that too (the upsampler's file too). Exit status 1 when a check fails.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import OrderedDict

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import numpy as np  # noqa: E402
import torch  # noqa: E402

import export as E  # noqa: E402
import furniture as F  # noqa: E402
import model as M  # noqa: E402
from train import to_pointe_raw  # noqa: E402

FAILED = []


def report(label, got, ref, rel=1e-4):
    got, ref = np.asarray(got, np.float64), np.asarray(ref, np.float64)
    if got.shape != ref.shape:
        print("  %-40s shape %s vs %s  FAIL" % (label, got.shape, ref.shape))
        FAILED.append(label)
        return
    err = float(np.abs(got - ref).max())
    scale = max(1.0, float(np.abs(ref).max()))
    ok = err <= rel * scale
    print("  %-40s max|d| %.3g (scale %.3g, limit %.1g x scale)  %s" % (label, err, scale, rel, "ok" if ok else "FAIL"))
    if not ok:
        FAILED.append(label)


def bpc(tool, kind, model, inputs, tmp, tag, quiet=False):
    cv = E._convert_module()
    inp, out = os.path.join(tmp, tag + ".in.safetensors"), os.path.join(tmp, tag + ".out.safetensors")
    header, blobs = cv.safetensors_bytes(inputs, OrderedDict(), "f32")
    cv.write_atomically(inp, header, blobs)
    t0 = time.time()
    p = subprocess.run([tool, kind, model, inp, out], capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit("bpc-forward %s failed (%d): %s" % (kind, p.returncode, p.stderr.strip()))
    if not quiet:
        print("  bpc-forward %s: %.2f s (%s)" % (kind, time.time() - t0, p.stderr.strip()))
    return cv.read_safetensors(out)[0]


def inpaint_inputs(net, B, seed):
    rng = np.random.default_rng(seed)
    N = net.n_points
    g = np.zeros((B, 6, N), np.float32)
    for b in range(B):
        pts, lab, _ = F.sample_shape(F.rng_for(seed, b, 77), F.CATEGORIES[b % 3], 2048, "none")
        idx = F.fps(pts, N, 0)
        g[b] = to_pointe_raw(pts[idx])
        m = lab[idx] == lab[idx][0]  # mask one part: coords 0, RGB 255 (BlendedPC run_inference.py)
        if b % 2:
            g[b, :3, m], g[b, 3:, m] = 0.0, 255.0
    x = (rng.standard_normal((B, 6, N)) * 0.8).astype(np.float32)
    t = np.array([0, 1017, 511, 3, 250, 800][:B], np.int32)
    emb = rng.standard_normal((B, net.clip_dim)).astype(np.float32)
    emb /= np.linalg.norm(emb, axis=1, keepdims=True)
    emb[-1] = 0.0  # the unconditional branch
    return x, t, emb, g


def check_inpaint(tool, path, tmp, tag):
    t, kind, cfg = E.read(path)
    net = M.InpaintE(cfg["width"], cfg["layers"], cfg["heads"], cfg["n_points"], cfg["clip_dim"])
    E.load_into(net, t)
    x, tt, emb, g = inpaint_inputs(net, 4, 3)
    with torch.no_grad():
        ref64 = net.double()(torch.from_numpy(x).double(), torch.from_numpy(tt).long(),
                             torch.from_numpy(emb).double(), torch.from_numpy(g).double()).numpy()
        ref32 = net.float()(torch.from_numpy(x), torch.from_numpy(tt).long(), torch.from_numpy(emb),
                            torch.from_numpy(g)).numpy()
    out = bpc(tool, "inpaint-e", path, OrderedDict(x=x, t=tt, embeddings=emb, guidance=g), tmp, tag)
    print("  output range %.3g..%.3g" % (ref64.min(), ref64.max()))
    report("%s: out (cached guidance) vs float64" % tag, out["out"], ref64)
    report("%s: out_uncached vs float64" % tag, out["out_uncached"], ref64)
    report("%s: PyTorch float32 vs float64" % tag, ref32, ref64)
    return float(np.abs(out["out"] - ref64).max())


def randomized_copy(path, out_path, seed=7):
    """The same names and shapes with random values (LayerNorm scales ~1, matrices ~1/sqrt(fan_in))."""
    t, kind, cfg = E.read(path)
    rng = np.random.default_rng(seed)
    r = OrderedDict()
    for k, v in t.items():
        if v.ndim >= 2:
            fan = v[0].size
            sd = 1.0 / np.sqrt(fan) * (0.5 if "zero_conv" in k else 1.0)
            r[k] = (rng.standard_normal(v.shape) * sd).astype(np.float32)
        elif k.endswith(".weight"):
            r[k] = (1.0 + 0.1 * rng.standard_normal(v.shape)).astype(np.float32)
        else:
            r[k] = (0.1 * rng.standard_normal(v.shape)).astype(np.float32)
    E.write(out_path, kind, cfg, r, "f16")


def check_clip(tool, path, tmp):
    t, kind, cfg = E.read(path)
    merges = bytes(t["bpe_merges"]).decode("utf-8")
    tok = E.bpe.Tokenizer(merges)
    clip = M.ClipText(tok.vocab_size, cfg["width"], cfg["layers"], cfg["heads"], cfg["embed_dim"], cfg.get("context", 77))
    E.load_into(clip, t, skip=("bpe_merges",))
    prompts = F.prompt_corpus() + ["", "  The TARGET has   SHORTER legs!!", "a chair's seat, 123", "a &amp; b",
                                   "shorter-legs", "legs_and_arms", "x" * 200, "unknown words like zebra"]
    toks = np.array([tok.tokenize(p) for p in prompts], np.int32)
    pj = np.frombuffer(json.dumps(prompts).encode("utf-8"), np.uint8).copy()
    out = bpc(tool, "clip-text", path, OrderedDict(tokens=toks[:4], prompts=pj), tmp, "clip")
    same = np.array_equal(out["prompt_tokens"], toks)
    bad = [prompts[i] for i in range(len(prompts)) if not np.array_equal(out["prompt_tokens"][i], toks[i])]
    print("  %-40s %d prompts: %s" % ("token ids (Python vs C++)", len(prompts), "equal" if same else "DIFFER"))
    if not same:
        print("    first differing: %r" % bad[:3])
        FAILED.append("token ids")
    with torch.no_grad():
        ref = torch.cat([clip.double()(torch.from_numpy(toks[i:i + 64]).long()) for i in range(0, len(toks), 64)])
    report("text encode (%d prompts)" % len(prompts), out["prompt_encode"], ref.numpy())
    return same


def check_seg(tool, path, category, tmp):
    t, kind, cfg = E.read(path)
    net = E.load_into(M.PointNetSeg(int(cfg["k"])), t)
    pts, lab, _ = F.sample_shape(F.rng_for(5, 0, 78), category, 2048, "none")
    p = M.segmenter_input(pts[F.fps(pts, 256, 0)]).astype(np.float32)
    with torch.no_grad():
        ref, _ = net.double()(torch.from_numpy(p.T[None]).double())
    ref = ref[0].numpy()
    out = bpc(tool, "pointnet-seg", path, OrderedDict(points=p), tmp, "seg-" + category)
    report("pointnet-seg %s log_probs" % category, out["log_probs"], ref, rel=1e-3)
    agree = float(np.mean(out["labels"] == ref.argmax(1)))
    print("  %-40s %.4f" % ("pointnet-seg %s label agreement" % category, agree))
    if agree < 0.99:
        FAILED.append("seg labels")


def upsampler_inputs(net, B, seed):
    rng = np.random.default_rng(seed)
    low = np.zeros((B, 6, net.cond_points), np.float32)
    for b in range(B):
        pts, _, _ = F.sample_shape(F.rng_for(seed, b, 80), F.CATEGORIES[b % 3], 1024, "none")
        low[b] = to_pointe_raw(pts[F.fps(pts, net.cond_points, 0)])
        low[b, 3:] = rng.uniform(0, 255, size=(3, net.cond_points))  # colours exercise channel_scales
    x = (rng.standard_normal((B, 6, net.n_points)) * 0.8).astype(np.float32)
    t = np.array([0, 1023, 511, 3][:B], np.int32)
    return x, t, low


def load_upsampler(path):
    t, kind, cfg = E.read(path)
    grid_dim = t["clip_embed.0.weight"].shape[0]
    net = M.Upsampler(cfg["width"], cfg["layers"], cfg["heads"], cfg["n_points"], cfg["cond_points"],
                      cfg.get("grid_tokens", 256), grid_dim)
    return E.load_into(net, t), cfg


def check_upsampler(tool, path, tmp, tag, sample_steps=0):
    net, cfg = load_upsampler(path)
    x, tt, low = upsampler_inputs(net, 4, 4)
    with torch.no_grad():
        n64 = net.double()
        ref64 = n64(torch.from_numpy(x).double(), torch.from_numpy(tt).long(), torch.from_numpy(low).double()).numpy()
        full = n64(torch.from_numpy(x[:1]).double(), torch.from_numpy(tt[:1]).long(),
                   torch.from_numpy(low[:1]).double(), full_grid=True).numpy()
    out = bpc(tool, "upsampler", path, OrderedDict(x=x, t=tt, low_res=low), tmp, tag)
    print("  output range %.3g..%.3g" % (ref64.min(), ref64.max()))
    report("%s: upsampler out vs float64" % tag, out["out"], ref64)
    report("%s: PyTorch one grid token vs %d" % (tag, net.grid_tokens), ref64[:1], full, rel=1e-7)
    if not sample_steps:
        return float(np.abs(out["out"] - ref64).max())
    net = net.float()
    low1 = low[:1].copy()
    low1[:, 3:] = 0.0  # the base model's colours: RGB 0 (as trained)
    g = torch.Generator().manual_seed(5)
    x_T = torch.randn((1, 6, net.n_points), generator=g)
    eps = [torch.zeros(1, 6, net.n_points) for _ in range(sample_steps)]  # s_churn 0: never added
    diff = M.Diffusion(1024, "linear")
    t0 = time.time()
    py = M.upsample_sample(net, diff, torch.from_numpy(low1), steps=sample_steps, x_T=x_T * M.UPSAMPLE_SIGMA_MAX,
                           eps=eps).numpy()
    t_py = time.time() - t0
    cpp = bpc(tool, "upsampler-sample", path, OrderedDict(low_res=low1, x_T=x_T.numpy(),
                                                          steps=np.array([sample_steps], np.int32)), tmp, tag + "-sample")
    print("  %d-step sampler: PyTorch %.1f s" % (sample_steps, t_py))
    report("%s: sampled cloud xyz (C++ vs PyTorch)" % tag, cpp["samples"][:, :3], py[:, :3], rel=2e-3)
    err = float(np.abs(cpp["samples"][:, :3] - py[:, :3]).max())
    same = np.array_equal(cpp["samples"][:, :, :net.cond_points], low1)
    print("  %-40s %s" % ("base points kept exactly (C++)", "yes" if same else "NO"))
    if not same:
        FAILED.append("upsampler base points")
    return err


def randomized_upsampler(path, out_path, seed=9):
    """randomized_copy for the upsampler, channel_scales / channel_biases kept (buffers)."""
    t, kind, cfg = E.read(path)
    rng = np.random.default_rng(seed)
    r = OrderedDict()
    for k, v in t.items():
        if k.startswith("channel_"):
            r[k] = v
        elif v.ndim >= 2:
            r[k] = (rng.standard_normal(v.shape) / np.sqrt(v[0].size)).astype(np.float32)
        elif k.endswith(".weight"):
            r[k] = (1.0 + 0.1 * rng.standard_normal(v.shape)).astype(np.float32)
        else:
            r[k] = (0.1 * rng.standard_normal(v.shape)).astype(np.float32)
    E.write(out_path, kind, cfg, r, "f16")


def check_cls(tool, path, tmp):
    t, kind, cfg = E.read(path)
    net = E.load_into(M.PointNetCls(int(cfg["n_classes"])), t)
    X = []
    for b in range(6):
        pts, _, _ = F.sample_shape(F.rng_for(6, b, 81), F.CATEGORIES[b % 3], 2048, "quarter")
        X.append(M.center_in_unit_sphere(pts[F.fps(pts, 1024, 0)]).T)
    X = np.stack(X).astype(np.float32)
    with torch.no_grad():
        ref = net.double()(torch.from_numpy(X).double()).numpy()
    out = bpc(tool, "pointnet-cls", path, OrderedDict(points=X), tmp, "cls")
    report("pointnet-cls logits", out["logits"], ref, rel=1e-4)
    same = np.array_equal(out["logits"].argmax(1), ref.argmax(1))
    print("  %-40s %s (%s)" % ("pointnet-cls classes", "equal" if same else "DIFFER",
                               ", ".join(cfg["class_names"][i] for i in ref.argmax(1))))
    if not same:
        FAILED.append("cls classes")
    return float(np.abs(out["logits"] - ref).max())


def check_edit(blendedpc, models, category, tmp, steps=16, t_r=5, guidance=3.0):
    """The whole blended edit: `blendedpc edit --record-noise` on a generated shape, then the same
    copy and edit passes in PyTorch (model.karras_sample) on the engine's own sampled points,
    mask and recorded noise; the two outputs must agree."""
    import evaluate as V
    net, clip, tok, _ = E.load_exported(models, category)
    pts, lab, _ = F.sample_shape(F.rng_for(11, 0, 79), category, 2048, "none")
    d = os.path.join(tmp, "edit-" + category)
    os.makedirs(d, exist_ok=True)
    F.write_ply(os.path.join(d, "in.ply"), pts)
    np.savetxt(os.path.join(d, "labels.txt"), lab, fmt="%d")
    part = {"chair": "leg", "table": "top", "lamp": "shade"}[category]
    prompt = F.canonical_prompt(category, part, {"leg": "leg_length", "top": "top_thickness",
                                                 "shade": "shade_scale"}[part], -1)
    noise_path = os.path.join(d, "noise.safetensors")
    cmd = [blendedpc, "edit", "--in", os.path.join(d, "in.ply"), "--category", category, "--prompt", prompt,
           "--labels", os.path.join(d, "labels.txt"), "--models", models, "--no-upsample", "--steps", str(steps),
           "--t-r", str(t_r), "--guidance", str(guidance), "--threads", "1", "--out", os.path.join(d, "out"),
           "--record-noise", noise_path, "-q"]
    t0 = time.time()
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit("blendedpc edit failed: %s" % p.stderr)
    t_cpp = time.time() - t0
    meta = json.load(open(os.path.join(d, "out", "metadata.json")))
    c, s = np.array(meta["normalization"]["center"]), float(meta["normalization"]["scale"])
    n = net.n_points
    to_model = lambda q: F.shapetalk_to_pointe((q - c) * s)  # noqa: E731  source frame -> model frame
    inp = to_model(V.read_ply_xyz(os.path.join(d, "out", "input_%d.ply" % n)))
    mask = V.read_ply_labels(os.path.join(d, "out", "masked.ply")) == 1
    out_cpp = to_model(V.read_ply_xyz(os.path.join(d, "out", "output_%d.ply" % n)))
    copy_cpp = to_model(V.read_ply_xyz(os.path.join(d, "out", "copy.ply")))
    rec, _ = E._convert_module().read_safetensors(noise_path)
    x_T = torch.from_numpy(rec["noise.copy.base.x_T"].astype(np.float32)) * 120.0  # sigma_max (BlendedPC sampler settings)
    eps = [torch.from_numpy(rec["noise.copy.base.eps_%d" % i].astype(np.float32)) for i in range(steps)]
    g = torch.zeros(1, 6, n)
    g[0, :3] = torch.from_numpy(inp.T.astype(np.float32))
    mk = torch.from_numpy(mask)[None]
    with torch.no_grad():
        e_copy = M.text_vectors(clip, torch.tensor([tok.tokenize(F.COPY_PROMPT)]))
        e_edit = M.text_vectors(clip, torch.tensor([tok.tokenize(prompt)]))
    diff = M.Diffusion(1024)
    t0 = time.time()
    copy0, (_, _, traj) = M.karras_sample(net, diff, e_copy, g, steps=steps, guidance_scale=guidance, x_T=x_T,
                                          eps=eps, record=True)
    out, _ = M.karras_sample(net, diff, e_edit, M.masked_guidance(g, mk), steps=steps, guidance_scale=guidance,
                             x_T=x_T, eps=eps, start=steps - t_r, pin=(traj, ~mk))
    t_py = time.time() - t0
    out_py = M.unscale_channels(out)[0, :3].numpy().T
    copy_py = M.unscale_channels(copy0)[0, :3].numpy().T
    print("  %s: %r, %d of %d points edited; C++ %.1f s (incl. load), PyTorch %.1f s"
          % (category, prompt, int(mask.sum()), n, t_cpp, t_py))
    report("edit %s: copy pass output (xyz)" % category, copy_cpp, copy_py, rel=2e-3)
    report("edit %s: edited output (xyz)" % category, out_cpp, out_py, rel=2e-3)
    kept = ~mask
    report("edit %s: kept points (xyz)" % category, out_cpp[kept], out_py[kept], rel=2e-3)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--models", required=True)
    ap.add_argument("--bpc-forward", required=True)
    ap.add_argument("--category", default="chair")
    ap.add_argument("--randomized", action="store_true")
    ap.add_argument("--keep", action="store_true")
    ap.add_argument("--blendedpc", default="", help="the CLI: also compare a whole blended edit")
    ap.add_argument("--edit-steps", type=int, default=16)
    ap.add_argument("--upsample-steps", type=int, default=64, help="the upsampler sampler check's steps (0: off)")
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    tmp = tempfile.mkdtemp(prefix="bpc-train-check-")
    ip = os.path.join(a.models, "inpaint-e-%s.safetensors" % a.category)
    if os.path.exists(ip):
        print("Inpaint-E (%s):" % ip)
        check_inpaint(a.bpc_forward, ip, tmp, "trained")
        if a.randomized:
            rp = os.path.join(tmp, "inpaint-e-randomized.safetensors")
            randomized_copy(ip, rp)
            check_inpaint(a.bpc_forward, rp, tmp, "randomized")
    cp = os.path.join(a.models, "clip-vit-l14-text.safetensors")
    if os.path.exists(cp):
        print("CLIP text:")
        check_clip(a.bpc_forward, cp, tmp)
    up = os.path.join(a.models, E.UPSAMPLER_FILE)
    if os.path.exists(up):
        print("Upsampler (%s):" % up)
        check_upsampler(a.bpc_forward, up, tmp, "upsampler", a.upsample_steps)
        if a.randomized:
            rp = os.path.join(tmp, "upsampler-randomized.safetensors")
            randomized_upsampler(up, rp)
            check_upsampler(a.bpc_forward, rp, tmp, "upsampler-randomized", min(a.upsample_steps, 8))
    clp = os.path.join(a.models, E.CLS_FILE)
    if os.path.exists(clp):
        print("Shape classifier (%s):" % clp)
        check_cls(a.bpc_forward, clp, tmp)
    for c in F.CATEGORIES:
        sp = os.path.join(a.models, "pointnet-seg-%s.safetensors" % c)
        if os.path.exists(sp):
            print("PointNet %s:" % c)
            check_seg(a.bpc_forward, sp, c, tmp)
    if a.blendedpc:
        print("Blended edit (C++ engine vs PyTorch sampler, the engine's recorded noise):")
        for c in F.CATEGORIES:
            check_edit(a.blendedpc, a.models, c, tmp, steps=a.edit_steps, t_r=min(5, a.edit_steps))
    if not a.keep:
        import shutil
        shutil.rmtree(tmp, ignore_errors=True)
    print("check_cpp: %s" % ("all checks passed" if not FAILED else "FAILED: " + ", ".join(FAILED)))
    return 1 if FAILED else 0


if __name__ == "__main__":
    sys.exit(main())
