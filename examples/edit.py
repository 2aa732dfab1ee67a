"""blendedpc from Python, notebook style: edit a chair's legs, look at the
result, measure it. Run with the module on the path, e.g.
    PYTHONPATH=build/python python3 examples/edit.py MODELS_DIR [chair.ply]
"""
import sys

import numpy as np

import blendedpc

models = sys.argv[1] if len(sys.argv) > 1 else None  # None: blendedpc.default_models_dir()
session = blendedpc.Session(models)                   # models load on first use, then stay

# %% A shape: a file, or any (N, 3) array (here a chair of boxes, Y up).
if len(sys.argv) > 2:
    points, rgb, _ = blendedpc.read_cloud(sys.argv[2])
else:
    rng = np.random.default_rng(0)
    boxes = [((-.25, .25), (.40, .46), (-.25, .25)), ((-.25, .25), (.46, 1.0), (-.25, -.20))]
    boxes += [((x - .03, x + .03), (0, .40), (z - .03, z + .03)) for x in (-.22, .22) for z in (-.22, .22)]
    points = np.concatenate([rng.uniform([b[0][0], b[1][0], b[2][0]], [b[0][1], b[1][1], b[2][1]], (500, 3))
                             for b in boxes]).astype(np.float32)

# %% Edit, with a progress bar (tqdm when installed: each stage restarts it).
try:
    from tqdm import tqdm
    bar = tqdm()

    def progress(step, total):
        if step == 0:
            bar.reset(total=total)
        bar.update(step - bar.n)
except ImportError:
    progress = None

r = session.edit(points, "shorter legs", category="chair", part="leg", t_r=20, seed=0, progress=progress)
print(r, "-", r.metadata["points_edited"], "points edited,", f"{r.seconds:.1f} s")

# %% The arrays: r.points (M, 3) float32, r.rgb (M, 3) uint8, r.copy (N, 3), r.mask (N,) bool.
edited_part = r.base[r.mask]
print("edited part's height before / after:", np.ptp(r.sampled[r.mask][:, 1]), np.ptp(edited_part[:, 1]))

# %% Metrics (ShapeTalk frame, as blendedpc metrics): GD and the paper's l-GD.
print("GD   x1000:", blendedpc.gd(r.sampled, r.base, points=0))
print("l-GD x1000:", blendedpc.lgd(r.sampled, r.base, r.mask.astype(np.int32), points=0))

# %% Save it as blendedpc edit would (binary PLY with colours).
blendedpc.write_cloud("edited.ply", r.points, r.rgb)
