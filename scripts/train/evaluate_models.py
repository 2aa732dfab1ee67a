#!/usr/bin/python3
"""Acceptance measurements of the shape classifier, the upsampler and the SDF model.

  evaluate_models.py cls      --models DIR [--shapes 300] [--meshes DIR] [--out FILE.json]
  evaluate_models.py upsample --models DIR [--shapes 24] [--steps 64] [--out FILE.json]
  evaluate_models.py sdf      --models DIR [--shapes 6] [--grid 128] [--out FILE.json]

Every figure is on held-out procedural shapes: furniture.rng_for(--seed, i, stream) with
--seed 1000 by default, while training draws from seed 0 (train.py); the files are read
as exported (F16 widened), i.e. what the engine runs.

cls       accuracy per category on --shapes shapes (FPS to 256 / 1024 points of a 2048-point
          surface sample, quarter-turn yaw, center_in_unit_sphere), and the predicted class of
          every Sweet Home 3D mesh (chairs/ tables/ lamps/ folders name the category), at 1024
          points.
upsample  per shape: A, B, C three independent 1024-point surface samples; the condition is
          the 256 FPS points of A; U = the upsampled 1024-point cloud (the engine's sampler:
          Karras Heun, sigma_max 160, s_churn 0, no guidance, --steps). Chamfer(U, B) against
          the sampling floor Chamfer(C, B) (mean-Euclidean Chamfer, evaluate.chamfer);
          acceptance: mean ratio <= 1.25. Also checks U keeps the condition points exactly.
sdf       marching cubes of the predicted SDF (point_e/util/pc_to_mesh.py marching_cubes_mesh:
          grid --grid, side_length 1.02, level 0, skimage.measure.marching_cubes lewiner) on
          the cloud (a 1024-point surface sample), then Chamfer(mesh surface sample, a fresh
          surface sample of the true shape) (2048 points each) against 2 x the upsampled
          cloud's Chamfer (measured by `upsample` on the same seeds, or --upsample-json).
Use /usr/bin/python3; one thread (torch.set_num_threads(1)).
"""
import argparse
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import numpy as np  # noqa: E402
import torch  # noqa: E402

import export as E  # noqa: E402
import furniture as F  # noqa: E402
import model as M  # noqa: E402
from evaluate import chamfer  # noqa: E402
from train import to_pointe_raw  # noqa: E402

STREAM_CLS_EVAL, STREAM_UP_EVAL, STREAM_SDF_EVAL = 61, 63, 65


def save(out, obj):
    if out:
        tmp = out + ".tmp"
        with open(tmp, "w") as f:
            json.dump(obj, f, indent=1)
        os.replace(tmp, out)


# ---------------------------------------------------------------------------------------------

def load_cls(models):
    t, kind, cfg = E.read(os.path.join(models, E.CLS_FILE))
    return E.load_into(M.PointNetCls(int(cfg["n_classes"])), t), cfg


def classify(net, pts):
    with torch.no_grad():
        return int(net(torch.from_numpy(M.center_in_unit_sphere(pts).T[None].astype(np.float32))).argmax(1)[0])


def eval_cls(a):
    import sh3d_agreement as S
    net, cfg = load_cls(a.models)
    names = cfg["class_names"]
    res = dict(models=a.models, seed=a.seed, per_points={})
    for n in (256, 1024):
        hits = {c: [0, 0] for c in F.CATEGORIES}
        for i in range(a.shapes):
            rng = F.rng_for(a.seed, i, STREAM_CLS_EVAL)
            c = F.CATEGORIES[i % 3]
            pts, _, _ = F.sample_shape(rng, c, 2048, "quarter")
            p = pts[F.fps(pts, n, int(rng.integers(0, len(pts))))]
            hits[c][0] += names[classify(net, p)] == c
            hits[c][1] += 1
        tot = sum(h[0] for h in hits.values()) / sum(h[1] for h in hits.values())
        res["per_points"][n] = dict(accuracy=tot, per_category={c: h[0] / h[1] for c, h in hits.items()})
        print("held-out procedural shapes, %4d points: accuracy %.1f%% (%s)" % (
            n, 100 * tot, ", ".join("%s %.1f%%" % (c, 100 * h[0] / h[1]) for c, h in hits.items())))
    rows = []
    if os.path.isdir(a.meshes):
        for cdir, cat in S.CATEGORY_DIRS.items():
            root = os.path.join(a.meshes, cdir)
            if not os.path.isdir(root):
                continue
            for m in sorted(os.listdir(root)):
                objs = [f for f in sorted(os.listdir(os.path.join(root, m))) if f.lower().endswith(".obj")]
                if not objs:
                    continue
                verts, tris = S.read_obj(os.path.join(root, m, objs[0]))
                if not tris:
                    continue
                pts, _ = S.sample_mesh(verts, tris, cat, 2048, np.random.default_rng(0))
                pts = F.apply_norm(pts, F.bbox_normalization(pts))
                pred = names[classify(net, pts[F.fps(pts, 1024, 0)])]
                rows.append(dict(category=cat, model=m, predicted=pred))
                print("  %-6s %-40s -> %s%s" % (cat, m, pred, "" if pred == cat else "   (wrong)"))
        ok = sum(r["predicted"] == r["category"] for r in rows)
        print("Sweet Home 3D meshes: %d of %d classified as their category (%.1f%%)" % (ok, len(rows),
                                                                                        100 * ok / max(1, len(rows))))
        for cat in F.CATEGORIES:
            rr = [r for r in rows if r["category"] == cat]
            print("  %s: %d of %d" % (cat, sum(r["predicted"] == cat for r in rr), len(rr)))
        res["sh3d"] = dict(rows=rows, agreement=ok / max(1, len(rows)))
    save(a.out, res)
    return 0


# ---------------------------------------------------------------------------------------------

def upsample_case(i, seed, m=256, n=1024):
    """(category, A, B, C): three independent n-point surface samples (ShapeTalk frame) of shape i."""
    rng = F.rng_for(seed, i, STREAM_UP_EVAL)
    c = F.CATEGORIES[i % 3]
    pts, _, _ = F.sample_shape(rng, c, 3 * n, "quarter")
    return c, pts[:n], pts[n:2 * n], pts[2 * n:], int(rng.integers(0, n))


def eval_upsample(a):
    import check_cpp as C
    net, cfg = C.load_upsampler(os.path.join(a.models, E.UPSAMPLER_FILE))
    net = net.float()
    diff = M.Diffusion(1024, "linear")
    m, n_new = net.cond_points, net.n_points
    rows = []
    t0 = time.time()
    for i in range(a.shapes):
        c, A, B, Cs, start = upsample_case(i, a.seed, m, m + n_new)
        low = torch.from_numpy(to_pointe_raw(A[F.fps(A, m, start)])[None])
        g = torch.Generator().manual_seed(a.seed * 1000 + i)
        out = M.upsample_sample(net, diff, low, steps=a.steps, generator=g)[0].numpy()
        kept = bool(np.array_equal(out[:, :m], low[0].numpy()))
        U = F.pointe_to_shapetalk(out[:3].T)
        cd_u = chamfer(U, B)[0]
        cd_f = chamfer(Cs, B)[0]
        cd_low = chamfer(F.pointe_to_shapetalk(low[0, :3].numpy().T), B)[0]
        rows.append(dict(shape=i, category=c, chamfer_upsampled=cd_u, chamfer_floor=cd_f, ratio=cd_u / cd_f,
                         chamfer_cond_only=cd_low, base_kept=kept))
        print("  %3d %-6s CD(U,B) %.5f  floor CD(C,B) %.5f  ratio %.3f  (cond alone %.5f)  base kept %s  %.0f s"
              % (i, c, cd_u, cd_f, cd_u / cd_f, cd_low, kept, time.time() - t0), flush=True)
    ratio = float(np.mean([r["ratio"] for r in rows]))
    mean_u = float(np.mean([r["chamfer_upsampled"] for r in rows]))
    mean_f = float(np.mean([r["chamfer_floor"] for r in rows]))
    print("upsampler (%s, %d steps, trained %s steps): mean CD(U,B) %.5f, floor %.5f, ratio of means %.3f, "
          "mean ratio %.3f (accept <= 1.25: %s); base points kept in %d of %d"
          % (a.models, a.steps, cfg.get("trained_steps"), mean_u, mean_f, mean_u / mean_f, ratio,
             "PASS" if ratio <= 1.25 else "FAIL", sum(r["base_kept"] for r in rows), len(rows)))
    save(a.out, dict(models=a.models, steps=a.steps, seed=a.seed, rows=rows, mean_ratio=ratio,
                     mean_chamfer_upsampled=mean_u, mean_chamfer_floor=mean_f, trained_steps=cfg.get("trained_steps")))
    return 0


# ---------------------------------------------------------------------------------------------

def load_sdf(path):
    t, kind, cfg = E.read(path)
    return E.load_into(M.sdf_from_config(cfg), t), cfg


def marching_cubes_mesh(net, cloud_pointe, grid=128, side_length=1.02, batch=4096):
    """point_e/util/pc_to_mesh.py marching_cubes_mesh (no vertex colours): (verts, faces) in the
    Point-E frame, or (None, None) when the level set is empty."""
    from skimage import measure
    voxel = side_length / (grid - 1)
    lo = -side_length / 2
    with torch.no_grad():
        lat = net.encode(torch.from_numpy(cloud_pointe.T[None].astype(np.float32)))
        vals = []
        for s in range(0, grid ** 3, batch):
            idx = np.arange(s, min(s + batch, grid ** 3), dtype=np.int64)
            xyz = np.stack([idx // (grid * grid), (idx // grid) % grid, idx % grid]).astype(np.float32)
            xyz = xyz * np.float32(voxel) + np.float32(lo)
            vals.append(net.predict(torch.from_numpy(xyz[None]), lat)[0].numpy())
    vol = np.concatenate(vals).reshape(grid, grid, grid)
    if np.all(vol < 0) or np.all(vol > 0):
        vol = vol - np.mean(vol)
    try:
        verts, faces, _, _ = measure.marching_cubes(vol, level=0, allow_degenerate=False, spacing=(voxel,) * 3)
    except (RuntimeError, ValueError):
        return None, None
    faces = faces[:, [1, 0, 2]]
    return (verts + np.float32(lo)).astype(np.float32), faces


def sample_triangles(verts, faces, n, rng):
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    pick = rng.choice(len(faces), size=n, p=area / area.sum())
    u, v = rng.random(n), rng.random(n)
    f = u + v > 1
    u[f], v[f] = 1 - u[f], 1 - v[f]
    return a[pick] + u[:, None] * (b[pick] - a[pick]) + v[:, None] * (c[pick] - a[pick])


def eval_sdf(a):
    net, cfg = load_sdf(os.path.join(a.models, E.SDF_FILE))
    up = json.load(open(a.upsample_json)) if a.upsample_json else None
    rows = []
    t0 = time.time()
    for i in range(a.shapes):
        rng = F.rng_for(a.seed, i, STREAM_SDF_EVAL)
        c = F.CATEGORIES[i % 3]
        pts, _, _, sdf = F.sample_shape_sdf(rng, c, 1024 + 2048, "quarter")
        cloud, truth = pts[:1024], pts[1024:]
        verts, faces = marching_cubes_mesh(net, F.shapetalk_to_pointe(cloud), a.grid)
        if verts is None:
            rows.append(dict(shape=i, category=c, chamfer_mesh=float("nan"), faces=0))
            print("  %3d %-6s empty level set" % (i, c))
            continue
        ms = F.pointe_to_shapetalk(sample_triangles(verts, faces, 2048, np.random.default_rng(i)))
        cd = chamfer(ms, truth)[0]
        cd_cloud = chamfer(cloud, truth)[0]
        rows.append(dict(shape=i, category=c, chamfer_mesh=cd, chamfer_cloud_floor=cd_cloud, faces=int(len(faces)),
                         true_sdf_at_mesh_abs_mean=float(np.abs(sdf(ms)).mean())))
        print("  %3d %-6s %6d faces  CD(mesh, truth) %.5f  (input cloud %.5f)  mean |true sdf| on mesh %.5f  %.0f s"
              % (i, c, len(faces), cd, cd_cloud, rows[-1]["true_sdf_at_mesh_abs_mean"], time.time() - t0), flush=True)
    cds = [r["chamfer_mesh"] for r in rows if np.isfinite(r["chamfer_mesh"])]
    mean_cd = float(np.mean(cds)) if cds else float("nan")
    line = "sdf (%s, grid %d, trained %s steps): mean CD(mesh, truth) %.5f over %d of %d shapes" % (
        a.models, a.grid, cfg.get("trained_steps"), mean_cd, len(cds), len(rows))
    if up:
        lim = 2 * up["mean_chamfer_upsampled"]
        line += "; limit 2 x upsampled cloud's CD = %.5f: %s" % (lim, "PASS" if mean_cd <= lim else "FAIL")
    print(line)
    save(a.out, dict(models=a.models, grid=a.grid, seed=a.seed, rows=rows, mean_chamfer_mesh=mean_cd,
                     trained_steps=cfg.get("trained_steps")))
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=["cls", "upsample", "sdf"])
    ap.add_argument("--models", required=True)
    ap.add_argument("--shapes", type=int, default=0)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=64)
    ap.add_argument("--grid", type=int, default=128)
    ap.add_argument("--meshes", default=os.path.join(HERE, "..", "..", "..", "shared", "realdata", "sweethome3d"))
    ap.add_argument("--upsample-json", default="")
    ap.add_argument("--out", default="")
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    if not a.shapes:
        a.shapes = dict(cls=300, upsample=24, sdf=6)[a.what]
    return dict(cls=eval_cls, upsample=eval_upsample, sdf=eval_sdf)[a.what](a)


if __name__ == "__main__":
    sys.exit(main())
