#!/usr/bin/python3
"""Evaluation of the demo model on held-out procedural shapes.

  evaluate.py (--run DIR | --models DIR) --out DIR [--shapes 10] [--steps 64] [--t-r 20]
              [--guidance 3] [--seed 1000] [--attributes a,b,...] [--mask gt|seg]
              [--blendedpc PATH [--cpp] [--render K]] [--bpc-forward PATH] [--threads 1]

--run evaluates a training checkpoint (EMA weights), --models the exported files
themselves (F16 as the engine reads them). Held-out shapes come from
furniture.rng_for(--seed, i, stream) with streams the trainer never uses.

Reported (table on stdout, everything in OUT/eval.json):
  * COPY Chamfer: the copy (reconstruction) pass output vs its input, against the
    Chamfer between two different held-out shapes of the same category;
    acceptance COPY <= 0.5 x same-category.
  * per attribute pair (short/long legs, thick/thin seat, ...; furniture.EVAL_ATTRIBUTES),
    for each of --shapes sources and both directions: BlendedPC's blended edit
    (copy pass with "COPY", edit pass from tau = steps - t_r with the kept points
    pinned; BlendedPC k_diffusion.py) with the canonical prompt ("the target has shorter legs").
    The part's attribute is measured on the output's edited points (furniture.MEASURES)
    and compared with the source and the true target: "right" = moved in the
    prompted direction, "half" = moved by >= 50 % of the true difference;
    acceptance: half in >= 9 of 10 per direction, and the kept region kept: per shape
    d = (kept Chamfer to the input) - (the COPY pass's, same source and points), and
    mean(d) <= 2 SE(d) + 0.02 mean(copy-kept) ("kept", "copy-kept" are the row's means,
    "mean d" and "limit" the test's sides; "copy-all" is the COPY's whole-shape Chamfer);
    a pair passes when both its directions do (acceptance: at least 6 pairs).
    "over" (not part of the acceptance) counts the shapes whose part moved more than
    twice the true change: farther from the target than the source was.
  * segmentation: point accuracy of the PointNet segmenters on held-out shapes
    (acceptance >= 90 %); with --bpc-forward also the C++ segmenter's labels.
  * --cpp: the same edits through the C++ engine (`blendedpc edit` on the exported
    files, --labels with the true parts, --no-upsample), measured the same way.
  * --render K: before/after PNGs (`blendedpc render`) of the first K cases per pair.

Chamfer here is the symmetric mean Euclidean nearest-neighbour distance,
1/2 (mean_a min_b |a-b| + mean_b min_a |a-b|), in the ShapeTalk frame (radius 0.4);
the GD-style value (squared distances, x1000, changeit3d chamfer_dists) is in the JSON as well.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import numpy as np  # noqa: E402
import torch  # noqa: E402

import export as E  # noqa: E402
import furniture as F  # noqa: E402
import model as M  # noqa: E402
from train import to_pointe_raw  # noqa: E402

STREAM_EVAL = 50
ACCEPT_PAIRS = 6  # the evaluation's goal: at least 6 attribute pairs pass, both directions


def chamfer(a, b):
    """(mean-Euclidean Chamfer, GD-style squared x1000) of two point sets [n,3], [m,3]."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if len(a) == 0 or len(b) == 0:
        return float("nan"), float("nan")
    d2 = ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)
    da, db = d2.min(1), d2.min(0)
    cd = 0.5 * (np.sqrt(da).mean() + np.sqrt(db).mean())
    gd = (da.sum() + db.sum()) / (len(a) + len(b)) * 1000.0
    return float(cd), float(gd)


def load_models(a):
    if a.models:
        net, clip, tok, _ = E.load_exported(a.models, "chair")
        segs = {}
        for c in F.CATEGORIES:
            p = os.path.join(a.models, "pointnet-seg-%s.safetensors" % c)
            if os.path.exists(p):
                t, kind, cfg = E.read(p)
                segs[c] = E.load_into(M.PointNetSeg(int(cfg["k"])), t)
        src = a.models
    else:
        cfg, merges, net, clip, st = E.load_run(a.run, a.weights)
        tok = E.bpe.Tokenizer(merges)
        segs = {}
        for c in F.CATEGORIES:
            p = os.path.join(a.run, "seg-%s.pt" % c)
            if os.path.exists(p):
                s = torch.load(p, map_location="cpu")
                m = M.PointNetSeg(len(F.PARTS[c]))
                m.load_state_dict(s["model"])
                segs[c] = m.eval()
        src = a.run
    return net.eval(), clip.eval(), tok, segs, src


def text_vec(clip, tok, prompts):
    with torch.no_grad():
        return M.text_vectors(clip, torch.tensor([tok.tokenize(p) for p in prompts]).long())


def segment(seg, pts_shapetalk):
    with torch.no_grad():
        lp, _ = seg(torch.from_numpy(M.segmenter_input(pts_shapetalk).T[None].astype(np.float32)))
    return lp[0].argmax(-1).numpy()


def text_separation(clip, tok, attributes):
    """Cosine between the text vectors of each pair's two canonical prompts ("thinner seat" vs
    "thicker seat"): near 1, the text tower does not tell the directions apart."""
    out = {}
    for attr in attributes:
        cat, part, key, how = F.ATTRIBUTES[attr]
        if how != "mul":
            continue
        v = text_vec(clip, tok, [F.canonical_prompt(cat, part, key, d) for d in (-1, 1)])
        out[attr] = float(v[0] @ v[1])
    return out


def build_cases(a, n_points):
    """Held-out cases: for each attribute, --shapes sources, both directions."""
    cases = []
    for attr in a.attributes:
        # A fixed index per attribute, its position in furniture.EVAL_ATTRIBUTES (main() refuses
        # any other), so that a case's shapes and its C++ engine noise depend on --seed, --shapes
        # and the attribute, not on which other attributes --attributes lists or in what order;
        # for the default list it is the list position. (The PyTorch engine draws one batch of
        # noise for all the cases, so its noise still depends on the list.)
        ai = F.EVAL_ATTRIBUTES.index(attr)
        cat, part, key, how = F.ATTRIBUTES[attr]
        for i in range(a.shapes):
            for j, d in enumerate((-1, 1)):
                rng = F.rng_for(a.seed, i, STREAM_EVAL + ai)
                pr = F.make_pair(rng, attribute=attr, direction=d, yaw="none")
                r2 = F.rng_for(a.seed, i, STREAM_EVAL + 100 + ai)
                idx = F.fps(pr["source_points"], n_points, 0)
                src = pr["source_points"][idx]
                mask = pr["source_labels"][idx] == pr["label"]
                m = int(mask.sum())
                tpp = pr["target_part_points"]
                tgt_part = tpp[F.fps(tpp, max(m, 1), int(r2.integers(0, len(tpp))))]
                cases.append(dict(attr=attr, cat=cat, part=part, key=key, dir=d, shape=i,
                                  engine_seed=(ai * a.shapes + i) * 2 + j,
                                  prompt=F.canonical_prompt(cat, part, key, d), src=src, mask=mask,
                                  labels=pr["source_labels"][idx], tgt_part=tgt_part,
                                  dense=pr["source_points"], dense_labels=pr["source_labels"],
                                  target_dense=pr["target_points"], target_labels=pr["target_labels"]))
    return cases


def measure_case(c, out_pts, copy_pts=None):
    f = F.MEASURES[c["key"]][1]
    m = c["mask"]
    s, t, o = f(c["src"][m]), f(c["tgt_part"]), f(out_pts[m])
    diff = t - s
    frac = (o - s) / diff if abs(diff) > 1e-9 else float("nan")
    r = dict(source=s, target=t, output=o, fraction=frac, right=bool(np.sign(o - s) == np.sign(diff)),
             half=bool(frac >= 0.5), kept_chamfer=chamfer(out_pts[~m], c["src"][~m])[0])
    if copy_pts is not None:
        r["copy_chamfer"], r["copy_gd"] = chamfer(copy_pts, c["src"])
        r["copy_kept_chamfer"] = chamfer(copy_pts[~m], c["src"][~m])[0]
    return r


def run_pytorch(a, net, clip, tok, cases):
    diff = M.Diffusion(1024)
    gen = torch.Generator().manual_seed(a.seed)
    # One copy pass per distinct source (both directions of a shape share it).
    keys, uniq = {}, []
    for c in cases:
        k = c["src"].tobytes()
        if k not in keys:
            keys[k] = len(uniq)
            uniq.append(c["src"])
        c["u"] = keys[k]
    G = torch.from_numpy(np.stack([to_pointe_raw(s) for s in uniq]))
    t0 = time.time()
    copy_emb = text_vec(clip, tok, [F.COPY_PROMPT] * len(uniq))
    copy0, (x_T, eps, traj) = M.karras_sample(net, diff, copy_emb, G, steps=a.steps, guidance_scale=a.guidance,
                                              generator=gen, record=True)
    t_copy = time.time() - t0
    idx = torch.tensor([c["u"] for c in cases])
    mask = torch.from_numpy(np.stack([c["mask"] for c in cases]))
    g_edit = M.masked_guidance(G[idx], mask)
    emb = text_vec(clip, tok, [c["prompt"] for c in cases])
    t0 = time.time()
    if a.mode == "inpaint-only":
        out, _ = M.karras_sample(net, diff, emb, g_edit, steps=a.steps, guidance_scale=a.guidance, x_T=x_T[idx],
                                 eps=[e[idx] for e in eps])
    else:
        out, _ = M.karras_sample(net, diff, emb, g_edit, steps=a.steps, guidance_scale=a.guidance, x_T=x_T[idx],
                                 eps=[e[idx] for e in eps], start=a.steps - a.t_r,
                                 pin=([tr[idx] for tr in traj], ~mask))
    t_edit = time.time() - t0
    out = M.unscale_channels(out).numpy()
    copy = M.unscale_channels(copy0).numpy()
    for i, c in enumerate(cases):
        c["out"] = F.pointe_to_shapetalk(out[i, :3].T)
        c["copy"] = F.pointe_to_shapetalk(copy[c["u"], :3].T)
    return dict(py_copy_pass_seconds=t_copy, py_edit_pass_seconds=t_edit)


def run_cpp(a, cases, models_dir, tmp):
    """Each case through `blendedpc edit` (the exported files; --labels = the true parts)."""
    t0 = time.time()
    for k, c in enumerate(cases):
        d = os.path.join(tmp, "cpp-%03d" % k)
        os.makedirs(d, exist_ok=True)
        F.write_ply(os.path.join(d, "in.ply"), c["dense"])
        np.savetxt(os.path.join(d, "labels.txt"), c["dense_labels"], fmt="%d")
        cmd = [a.blendedpc, "edit", "--in", os.path.join(d, "in.ply"), "--category", c["cat"], "--prompt",
               c["prompt"], "--labels", os.path.join(d, "labels.txt"), "--models", models_dir, "--no-upsample",
               "--steps", str(a.steps), "--t-r", str(a.t_r), "--guidance", str(a.guidance), "--seed", str(c["engine_seed"]),
               "--threads", str(a.threads), "--out", os.path.join(d, "out"), "-q"]
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0:
            raise SystemExit("blendedpc edit failed: %s\n%s" % (" ".join(cmd), p.stderr))
        n = len(c["src"])
        o = read_ply_xyz(os.path.join(d, "out", "output_%d.ply" % n))
        inp = read_ply_xyz(os.path.join(d, "out", "input_%d.ply" % n))
        mk = read_ply_labels(os.path.join(d, "out", "masked.ply")) == 1
        cc = dict(c, src=inp, mask=mk)
        f = F.MEASURES[c["key"]][1]
        r = measure_case(cc, o, read_ply_xyz(os.path.join(d, "out", "copy.ply")))
        r["target"] = f(c["tgt_part"])  # same true target as the PyTorch run
        r["fraction"] = (r["output"] - r["source"]) / (r["target"] - r["source"])
        r["right"] = bool(np.sign(r["output"] - r["source"]) == np.sign(r["target"] - r["source"]))
        r["half"] = bool(r["fraction"] >= 0.5)
        c["cpp"] = r
        c["cpp_out"], c["cpp_src"], c["cpp_mask"] = o, inp, mk
    return time.time() - t0


def _ply_header(path):
    with open(path, "rb") as f:
        raw = f.read()
    end = raw.index(b"end_header\n") + len(b"end_header\n")
    head = raw[:end].decode().split("\n")
    n = int(next(l for l in head if l.startswith("element vertex")).split()[2])
    props = [(l.split()[1], l.split()[2]) for l in head if l.startswith("property")]
    fmt = next(l for l in head if l.startswith("format")).split()[1]
    return raw[end:], n, props, fmt


_PLY_T = {"float": "<f4", "float32": "<f4", "double": "<f8", "uchar": "u1", "uint8": "u1", "int": "<i4",
          "int32": "<i4", "uint": "<u4", "short": "<i2", "ushort": "<u2", "char": "i1"}


def _ply_array(path):
    body, n, props, fmt = _ply_header(path)
    if fmt == "ascii":
        vals = np.array(body.decode().split()[:n * len(props)], np.float64).reshape(n, len(props))
        return {name: vals[:, i] for i, (t, name) in enumerate(props)}
    dt = np.dtype([(name, _PLY_T[t]) for t, name in props])
    a = np.frombuffer(body[:n * dt.itemsize], dt)
    return {name: a[name] for name in a.dtype.names}


def read_ply_xyz(path):
    a = _ply_array(path)
    return np.stack([a["x"], a["y"], a["z"]], 1).astype(np.float64)


def read_ply_labels(path):
    a = _ply_array(path)
    key = next(k for k in a if k in ("label", "labels", "part", "scalar_label"))
    return np.asarray(a[key]).astype(np.int64)


def seg_accuracy(a, segs, n_points):
    res = {}
    for c, seg in segs.items():
        correct = total = 0
        per = []
        cpp_agree = None
        pts_all = []
        for i in range(a.seg_shapes):
            rng = F.rng_for(a.seed, i, STREAM_EVAL + 200 + F.CATEGORIES.index(c))
            pts, lab, _ = F.sample_shape(rng, c, 2048, "quarter")
            idx = F.fps(pts, n_points, 0)
            pred = segment(seg, pts[idx])
            per.append(float(np.mean(pred == lab[idx])))
            correct += int(np.sum(pred == lab[idx]))
            total += len(idx)
            pts_all.append((pts[idx], pred))
        if a.bpc_forward:
            agree = []
            p = os.path.join(a.models, "pointnet-seg-%s.safetensors" % c) if a.models else None
            if p and os.path.exists(p):
                import check_cpp as C
                tmp = tempfile.mkdtemp(prefix="bpc-eval-seg-")
                for j, (q, pred) in enumerate(pts_all[:10]):
                    from collections import OrderedDict
                    o = C.bpc(a.bpc_forward, "pointnet-seg", p,
                              OrderedDict(points=M.segmenter_input(q).astype(np.float32)), tmp, "s%d" % j, quiet=True)
                    agree.append(float(np.mean(o["labels"] == pred)))
                cpp_agree = float(np.mean(agree))
        res[c] = dict(accuracy=correct / total, worst_shape=min(per), shapes=len(per), cpp_label_agreement=cpp_agree)
    return res


def render(a, cases, out_dir, eng="py"):
    os.makedirs(out_dir, exist_ok=True)
    done = {}
    files = []
    for c in cases:
        key = (c["attr"], c["dir"])
        if done.get(key, 0) >= a.render:
            continue
        done[key] = done.get(key, 0) + 1
        base = os.path.join(out_dir, "%s-%s-%d" % (c["attr"], "dec" if c["dir"] < 0 else "inc", c["shape"]))
        if eng == "py":
            src, out, lab = c["src"], c["out"], c["mask"].astype(np.int64)
            F.write_ply(base + "-copy.ply", c["copy"], lab)
        else:
            src, out, lab = c["cpp_src"], c["cpp_out"], c["cpp_mask"].astype(np.int64)
        F.write_ply(base + "-input.ply", src, lab)  # the edited part in the second colour
        F.write_ply(base + "-output.ply", out, lab)
        png = base + ".png"
        p = subprocess.run([a.blendedpc, "render", "--in", base + "-input.ply", "--in", base + "-output.ply",
                            "--fit", "0.4", "--same-frame", "--out", png], capture_output=True, text=True)
        if p.returncode == 0:
            files.append(png)
        else:
            print("render failed: %s" % p.stderr.strip())
    return files


def summarize(cases, eng, a):
    """COPY / same-category Chamfer and the per-pair edit table of one engine."""
    copy_by_cat, same = {}, {}
    by_cat = {}
    for c in cases:
        if c["dir"] < 0:
            by_cat.setdefault(c["cat"], []).append(c["src"])
            copy_by_cat.setdefault(c["cat"], []).append(c[eng]["copy_chamfer"])
    for cat, srcs in by_cat.items():
        v = [chamfer(srcs[i], srcs[(i + 1) % len(srcs)])[0] for i in range(len(srcs))] if len(srcs) > 1 else []
        same[cat] = float(np.mean(v)) if v else float("nan")
    copy_cd = {k: float(np.mean(v)) for k, v in copy_by_cat.items()}
    copy_all = float(np.mean([x for v in copy_by_cat.values() for x in v]))
    same_all = float(np.mean(list(same.values())))
    ok_copy = copy_all <= 0.5 * same_all
    tag = "PyTorch" if eng == "py" else "C++ engine"
    print("\n[%s] COPY Chamfer (mean Euclidean, ShapeTalk units) vs same-category Chamfer:" % tag)
    for cat in sorted(copy_cd):
        print("  %-6s copy %.4f   same-category %.4f   ratio %.2f" % (cat, copy_cd[cat], same[cat],
                                                                     copy_cd[cat] / same[cat]))
    print("  all    copy %.4f   same-category %.4f   ratio %.2f   (acceptance <= 0.50: %s)"
          % (copy_all, same_all, copy_all / same_all, "PASS" if ok_copy else "fail"))
    rows = []
    print("\n[%s] edits (%d shapes per direction; the attribute measured on the edited points):" % (tag, a.shapes))
    print("  %-20s %-3s %-30s %6s %6s %6s %8s %8s %9s %9s %9s %9s %5s" % (
        "attribute", "dir", "prompt", "right", ">=50%", "over", "med.frac", "kept", "copy-kept", "mean d", "limit",
        "copy-all", ""))
    all_pass = True
    for attr in a.attributes:
        for d in (-1, 1):
            cs = [c for c in cases if c["attr"] == attr and c["dir"] == d]
            rs = [c[eng] for c in cs]
            right = sum(r["right"] for r in rs)
            half = sum(r["half"] for r in rs)
            # Not part of the acceptance: "over" counts the shapes whose part moved more than
            # twice the true change, i.e. ended farther from the target than the source was
            # (collapsed legs measure as "right" and ">= 50 %").
            over = sum(bool(r["fraction"] > 2.0) for r in rs)
            medf = float(np.median([r["fraction"] for r in rs]))
            kept = float(np.mean([r["kept_chamfer"] for r in rs]))
            # The kept region is held to the COPY pass on the same sources and
            # the same points: its kept region (a region's Chamfer differs from
            # the whole shape's: thin legs reconstruct worse than a seat).
            # The whole-shape COPY Chamfer of the same sources is printed too.
            copy_row = float(np.mean([r["copy_chamfer"] for r in rs]))
            copy_kept = float(np.mean([r["copy_kept_chamfer"] for r in rs]))
            # Paired test per shape: d = kept - copy-kept; the row keeps the region when
            # mean(d) <= 2 SE(d) + 0.02 mean(copy-kept) (a difference within sampling noise,
            # or under 2 % of the COPY pass's own kept Chamfer).
            dk = np.array([r["kept_chamfer"] - r["copy_kept_chamfer"] for r in rs], np.float64)
            se = float(dk.std(ddof=1) / np.sqrt(len(dk))) if len(dk) > 1 else 0.0
            kept_limit = 2.0 * se + 0.02 * copy_kept
            kept_ok = bool(dk.mean() <= kept_limit)
            ok = half >= int(np.ceil(0.9 * len(rs))) and kept_ok
            all_pass &= ok
            rows.append(dict(attribute=attr, direction=d, prompt=cs[0]["prompt"], right=right, half=half, over=over,
                             n=len(rs),
                             median_fraction=medf, kept_chamfer=kept, copy_kept_chamfer=copy_kept,
                             copy_chamfer_same_sources=copy_row, kept_diff_mean=float(dk.mean()), kept_diff_se=se,
                             kept_limit=kept_limit, kept_ok=kept_ok, passed=ok))
            print("  %-20s %-3s %-30s %3d/%-2d %3d/%-2d %3d/%-2d %8.2f %8.5f %9.5f %9.5f %9.5f %9.5f %5s"
                  % (attr, "-" if d < 0 else "+", cs[0]["prompt"][:30], right, len(rs), half, len(rs), over, len(rs),
                     medf, kept, copy_kept, dk.mean(), kept_limit, copy_row, "PASS" if ok else "fail"))
    both = [attr for attr in a.attributes if all(r["passed"] for r in rows if r["attribute"] == attr)]
    print("  pairs passing both directions: %d of %d (acceptance >= %d)%s"
          % (len(both), len(a.attributes), ACCEPT_PAIRS, (": " + ", ".join(both)) if both else ""))
    return dict(copy_chamfer=copy_cd, copy_chamfer_all=copy_all, same_category_chamfer=same,
                same_category_chamfer_all=same_all, copy_pass=ok_copy, edits=rows, edits_pass=all_pass,
                pairs_both_ways=both, pairs_pass=len(both) >= ACCEPT_PAIRS)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--run", help="training run folder (ckpt.pt, seg-<C>.pt)")
    g.add_argument("--models", help="exported models folder")
    ap.add_argument("--weights", choices=["ema", "raw"], default="ema")
    ap.add_argument("--out", required=True)
    ap.add_argument("--engine", choices=["py", "cpp", "both"], default="py",
                    help="who runs the edits: PyTorch, the C++ engine on --models (fast), or both")
    ap.add_argument("--shapes", type=int, default=10, help="held-out shapes per edit direction (0: no edits, segmentation only)")
    ap.add_argument("--seg-shapes", type=int, default=30, help="held-out shapes per category for segmentation (0: skip)")
    ap.add_argument("--steps", type=int, default=M.STEPS)
    ap.add_argument("--t-r", type=int, default=20)
    ap.add_argument("--guidance", type=float, default=M.GUIDANCE_SCALE)
    ap.add_argument("--mode", choices=["blend", "inpaint-only"], default="blend")
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--attributes", default=",".join(F.EVAL_ATTRIBUTES))
    ap.add_argument("--blendedpc", default="", help="the C++ CLI (for --engine cpp/both and --render)")
    ap.add_argument("--bpc-forward", default="", help="tools/bpc-forward (C++ segmenter agreement, with --models)")
    ap.add_argument("--render", type=int, default=0, help="PNG renders of the first K cases per pair")
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args(argv)
    a.attributes = [x for x in a.attributes.split(",") if x]
    bad = [x for x in a.attributes if x not in F.EVAL_ATTRIBUTES]
    if bad:  # the others (e.g. leg thickness, top shape) have no measure in furniture.MEASURES
        raise SystemExit("--attributes: cannot evaluate %s (expected some of: %s)"
                         % (", ".join(bad), ", ".join(F.EVAL_ATTRIBUTES)))
    a.t_r = min(a.t_r, a.steps)
    torch.set_num_threads(a.threads)
    engines = ["py", "cpp"] if a.engine == "both" else [a.engine]
    if "cpp" in engines and not (a.models and a.blendedpc):
        raise SystemExit("--engine cpp/both needs --models and --blendedpc")
    os.makedirs(a.out, exist_ok=True)
    net, clip, tok, segs, src = load_models(a)
    N = net.n_points
    t0 = time.time()
    cases = build_cases(a, N) if a.shapes > 0 else []  # --shapes 0: segmentation (and text) only
    if not cases:
        engines = []
    timing = {}
    if "py" in engines:
        timing = run_pytorch(a, net, clip, tok, cases)
        for c in cases:
            c["py"] = measure_case(c, c["out"], c["copy"])
    if "cpp" in engines:
        tmp = tempfile.mkdtemp(prefix="cpp-cases-", dir=a.out)
        timing["cpp_seconds"] = run_cpp(a, cases, a.models, tmp)
    print("\nmodel: %s  (N = %d, steps %d, t_r %d, guidance %g, mode %s, seed %d, %d cases)"
          % (src, N, a.steps, a.t_r, a.guidance, a.mode, a.seed, len(cases)))
    summary = {eng: summarize(cases, eng, a) for eng in engines}
    sep = text_separation(clip, tok, a.attributes)
    print("\ntext vectors, cosine between the two directions' prompts (1 = not told apart):\n  " +
          ", ".join("%s %.3f" % kv for kv in sep.items()))
    if len(engines) == 2:
        fr = [(c["py"]["fraction"], c["cpp"]["fraction"]) for c in cases]
        same_sign = float(np.mean([np.sign(p) == np.sign(q) for p, q in fr]))
        summary["py_vs_cpp"] = dict(
            same_direction=same_sign,
            median_abs_fraction_diff=float(np.median([abs(p - q) for p, q in fr])),
            pass_agreement=float(np.mean([r1["passed"] == r2["passed"] for r1, r2 in
                                          zip(summary["py"]["edits"], summary["cpp"]["edits"])])))
        print("\nPyTorch vs C++ (same cases, different noise): same direction in %.0f%% of cases, median |frac "
              "difference| %.2f, same pass/fail on %.0f%% of the pairs" % (
                  100 * same_sign, summary["py_vs_cpp"]["median_abs_fraction_diff"],
                  100 * summary["py_vs_cpp"]["pass_agreement"]))
    seg = seg_accuracy(a, segs, N) if segs and a.seg_shapes > 0 else {}
    if seg:
        print("\nSegmentation (held-out shapes, %d points):" % N)
        for c, r in seg.items():
            print("  %-6s accuracy %.3f  (worst shape %.3f, %d shapes)%s  %s"
                  % (c, r["accuracy"], r["worst_shape"], r["shapes"],
                     "" if r["cpp_label_agreement"] is None else "  C++ label agreement %.4f" % r["cpp_label_agreement"],
                     "PASS" if r["accuracy"] >= 0.9 else "fail"))
    pngs = render(a, cases, os.path.join(a.out, "renders"), engines[0]) if a.render and a.blendedpc and cases else []
    print("\ntiming: %s; total %.1f s" % (", ".join("%s %.1f s" % kv for kv in timing.items() if kv[1] is not None),
                                          time.time() - t0))
    if pngs:
        print("renders: %d PNGs in %s (input left, edit right)" % (len(pngs), os.path.join(a.out, "renders")))
    res = dict(model=src, points=N, steps=a.steps, t_r=a.t_r, guidance=a.guidance, mode=a.mode, seed=a.seed,
               shapes=a.shapes, engines=engines, summary=summary, segmentation=seg, text_separation=sep,
               renders=pngs, timing=timing,
               cases=[dict(attribute=c["attr"], direction=c["dir"], shape=c["shape"], prompt=c["prompt"],
                           points_edited=int(c["mask"].sum()), **{e: c[e] for e in engines}) for c in cases],
               chamfer="symmetric mean Euclidean NN distance, ShapeTalk frame; copy_gd = squared x1000 (changeit3d evaluation chamfer_dists)")
    with open(os.path.join(a.out, "eval.json"), "w") as f:
        json.dump(res, f, indent=1)
    print("wrote %s" % os.path.join(a.out, "eval.json"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
