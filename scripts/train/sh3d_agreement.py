#!/usr/bin/python3
"""Segmenter agreement on real Sweet Home 3D meshes whose OBJ groups name their parts.

  sh3d_agreement.py (--run DIR | --models DIR) [--meshes DIR] [--points 2048] [--out FILE.json]

Some Sweet Home 3D furniture models (Debian's `sweethome3d-furniture`; a copy of 39 of them is
in ../shared/realdata/sweethome3d) are split into OBJ groups or materials with part-like names:
`Seat`, `chair_back`, `table_legs`, `Glass_tabletop`, `Lamp_shade`, `Base`, ... For each such
model this samples the surface (area-weighted, each point labelled by its group), brings it
into the engine's frame (Y up, bounding-box centre at the origin, radius 0.4), takes the
model's N points by FPS, runs the category's PointNet segmenter and reports the share of
the points on part-named groups that get that part. Points on groups whose names say nothing
(`Material.002`, `Cube`, `chrome`) are left out of the count.

The name rules below are ours, written by reading the group names (several languages:
`sop` and `schienale` are Catalan/Italian seat and back). A model needs two different named
parts to be counted. Real meshes are outside the demo model's training distribution
(procedural four-legged chairs, tables, straight-tube lamps), so this measures how far the
segmenter carries over, not its accuracy on what it was trained for.
"""
import argparse
import json
import os
import re
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import numpy as np  # noqa: E402

import furniture as F  # noqa: E402

# Folder of the meshes -> category (the realdata layout: <category>s/<library>__<model>/<model>.obj).
CATEGORY_DIRS = {"chairs": "chair", "tables": "table", "lamps": "lamp"}

# (category) -> [(regex on a lower-cased group / material name, part or None)], first match
# wins; None: the name says nothing we can trust (a table "frame" is legs and rails).
NAME_RULES = {
    "chair": [(r"back|schienale|respaldo", "back"), (r"seat|(^|_)sop(_|$)|sedak|sedile", "seat"),
              (r"leg|feet|foot|gamba|pata", "leg"), (r"(^|_)arm(s|rest)?(_|$)", "arm")],
    "table": [(r"leg|feet|foot|pied|pata", "leg"), (r"frame", None),
              (r"top|plateau|(^|_)table(_|$)", "top"), (r"stretcher|shelf|socle|support", "support")],
    "lamp": [(r"shade|coupole|abajur", "shade"), (r"bulb|bombeta", "bulb"), (r"(^|_)base(_|$)|socle|stand", "base"),
             (r"tube|pole|stem", "tube")],
}


def part_of(category, name):
    n = name.lower()
    for rx, part in NAME_RULES[category]:
        if re.search(rx, n):
            return part
    return None


def triangle_part(category, tri):
    """The part a triangle's group names, else its material's, else None."""
    return part_of(category, tri[3]) or part_of(category, tri[4])


def read_obj(path):
    """Vertices [V, 3] and triangles [(i, j, k, group)] of an OBJ; a face's group is the part
    name of its `g`/`o` group if that names a part, else of its `usemtl` material."""
    verts, tris = [], []
    group = material = ""
    with open(path, errors="replace") as f:
        for line in f:
            t = line.split()
            if not t:
                continue
            if t[0] == "v" and len(t) >= 4:
                verts.append([float(t[1]), float(t[2]), float(t[3])])
            elif t[0] in ("g", "o"):
                group = " ".join(t[1:])
            elif t[0] == "usemtl":
                material = " ".join(t[1:])
            elif t[0] == "f" and len(t) >= 4:
                idx = []
                for w in t[1:]:
                    i = int(w.split("/")[0])
                    idx.append(i - 1 if i > 0 else len(verts) + i)
                for k in range(1, len(idx) - 1):  # fan over the polygon
                    tris.append((idx[0], idx[k], idx[k + 1], group, material))
    return np.asarray(verts, np.float64), tris


def sample_mesh(verts, tris, category, n, rng):
    """n area-weighted surface points, each with its part label (or -1)."""
    a = verts[[t[0] for t in tris]]
    b = verts[[t[1] for t in tris]]
    c = verts[[t[2] for t in tris]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    labels = np.asarray([F.part_label(category, p) if p else -1 for p in (triangle_part(category, t) for t in tris)])
    pick = rng.choice(len(tris), size=n, p=area / area.sum())
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    pts = a[pick] + u[:, None] * (b[pick] - a[pick]) + v[:, None] * (c[pick] - a[pick])
    return pts, labels[pick]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--run", help="training run folder (seg-<C>.pt)")
    g.add_argument("--models", help="exported models folder (pointnet-seg-<C>.safetensors)")
    ap.add_argument("--meshes", default=os.path.join(HERE, "..", "..", "..", "shared", "realdata", "sweethome3d"),
                    help="folder with chairs/ tables/ lamps/ of Sweet Home 3D OBJ models")
    ap.add_argument("--points", type=int, default=2048, help="surface samples before FPS to the model's N")
    ap.add_argument("--n", type=int, default=0, help="the segmenter's point count (default: the Inpaint-E model's)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="", help="write the results here (JSON)")
    a = ap.parse_args()
    if not os.path.isdir(a.meshes):
        raise SystemExit("%s: no such folder (the Sweet Home 3D meshes; see --meshes)" % a.meshes)

    import evaluate as EV  # torch and the models only once the arguments are good
    ns = argparse.Namespace(run=a.run, models=a.models, weights="ema")
    net, _, _, segs, src = EV.load_models(ns)
    n_points = a.n or int(net.n_points)

    rows = []
    for cdir, cat in CATEGORY_DIRS.items():
        root = os.path.join(a.meshes, cdir)
        if not os.path.isdir(root) or cat not in segs:
            continue
        for model in sorted(os.listdir(root)):
            objs = [f for f in sorted(os.listdir(os.path.join(root, model))) if f.lower().endswith(".obj")]
            if not objs:
                continue
            path = os.path.join(root, model, objs[0])
            verts, tris = read_obj(path)
            if not tris:
                continue
            named = sorted({p for p in (triangle_part(cat, t) for t in tris) if p})
            if len(named) < 2:
                continue
            rng = np.random.default_rng(a.seed)
            pts, lab = sample_mesh(verts, tris, cat, a.points, rng)
            pts = F.apply_norm(pts, F.bbox_normalization(pts))
            idx = F.fps(pts, n_points, 0)
            pred = EV.segment(segs[cat], pts[idx])
            lab = lab[idx]
            on = lab >= 0
            per_part = {}
            for p in named:
                k = F.part_label(cat, p)
                m = lab == k
                if m.any():
                    per_part[p] = dict(points=int(m.sum()), agreement=float(np.mean(pred[m] == k)))
            rows.append(dict(category=cat, model=model, parts=named, labelled_points=int(on.sum()),
                             agreement=float(np.mean(pred[on] == lab[on])) if on.any() else float("nan"),
                             per_part=per_part))

    print("segmenters: %s (N = %d); meshes: %s" % (src, n_points, os.path.normpath(a.meshes)))
    print("%-6s %-42s %8s %9s  per part" % ("cat", "model", "labelled", "agreement"))
    for r in rows:
        pp = ", ".join("%s %.0f%% of %d" % (p, 100 * v["agreement"], v["points"]) for p, v in r["per_part"].items())
        print("%-6s %-42s %8d %8.1f%%  %s" % (r["category"], r["model"], r["labelled_points"], 100 * r["agreement"], pp))
    tot = sum(r["labelled_points"] for r in rows)
    agree = sum(r["agreement"] * r["labelled_points"] for r in rows) / tot if tot else float("nan")
    print("all: %d models, %d labelled points, agreement %.1f%%" % (len(rows), tot, 100 * agree))
    if a.out:
        tmp = a.out + ".tmp"
        with open(tmp, "w") as f:
            json.dump(dict(segmenters=src, points=n_points, models=rows, agreement=agree), f, indent=1)
        os.replace(tmp, a.out)


if __name__ == "__main__":
    main()
