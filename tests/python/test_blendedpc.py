"""The Python module on tiny generated weights: its edit equals the CLI's output
byte for byte, bad arrays are handled as documented (python/module.cpp), two
sessions run in two threads, progress, cancellation and errors.

Run by CTest (label python) with PYTHONPATH=<build>/python, BLENDEDPC_TEST_BIN
(the blendedpc CLI), BLENDEDPC_TINY_TOOL (make-tiny-weights) and
BLENDEDPC_TEST_SCRATCH set.
"""
import json
import os
import shutil
import subprocess
import threading

import numpy as np
import pytest

blendedpc = pytest.importorskip("blendedpc")

BIN = os.environ.get("BLENDEDPC_TEST_BIN", "")
TINY_TOOL = os.environ.get("BLENDEDPC_TINY_TOOL", "")
SCRATCH = os.environ.get("BLENDEDPC_TEST_SCRATCH", "")
if not (BIN and TINY_TOOL and SCRATCH):
    pytest.skip("BLENDEDPC_TEST_BIN, BLENDEDPC_TINY_TOOL and BLENDEDPC_TEST_SCRATCH are not set (run through ctest)",
                allow_module_level=True)

# A short schedule keeps every edit well under a second on tiny weights.
FAST = dict(steps=4, t_r=2, upsample_steps=2)
BASE = dict(FAST, upsample=False)  # the base stage only
FAST_CLI = ["--steps", "4", "--t-r", "2", "--upsample-steps", "2"]


@pytest.fixture(scope="session")
def scratch():
    shutil.rmtree(SCRATCH, ignore_errors=True)
    os.makedirs(SCRATCH)
    return SCRATCH


@pytest.fixture(scope="session")
def tiny(scratch):
    d = os.path.join(scratch, "tiny")
    subprocess.run([TINY_TOOL, "--out", d], check=True, stdout=subprocess.DEVNULL)
    return d


def make_chair(n=3000, seed=5):
    """A chair of boxes (seat, back, four legs), Y up, float32, with part labels (back 0, seat 1, leg 2)."""
    rng = np.random.default_rng(seed)
    boxes = [((-.25, .25), (.40, .46), (-.25, .25), 1), ((-.25, .25), (.46, 1.0), (-.25, -.20), 0)]
    for sx in (-1, 1):
        for sz in (-1, 1):
            boxes.append(((sx * .22 - .03, sx * .22 + .03), (0, .40), (sz * .22 - .03, sz * .22 + .03), 2))
    pts = np.empty((n, 3), np.float32)
    labels = np.empty(n, np.int32)
    for i in range(n):
        b = boxes[i % len(boxes)]
        pts[i] = [rng.uniform(*b[0]), rng.uniform(*b[1]), rng.uniform(*b[2])]
        labels[i] = b[3]
    return pts, labels


def write_ply_numpy(path, pts):
    """Binary little-endian PLY with float x y z, written here (independently of the module's writer)."""
    with open(path, "wb") as f:
        f.write(b"ply\nformat binary_little_endian 1.0\nelement vertex %d\n" % len(pts))
        f.write(b"property float x\nproperty float y\nproperty float z\nend_header\n")
        f.write(np.ascontiguousarray(pts, "<f4").tobytes())


def read_ply_numpy(path):
    """Reads a binary little-endian vertex-only PLY (float xyz, optional uchar rgb, optional int label)."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode().splitlines()
    assert "format binary_little_endian 1.0" in header
    n = int([h for h in header if h.startswith("element vertex")][0].split()[2])
    types = {"float": "<f4", "uchar": "u1", "int": "<i4"}
    fields = [(h.split()[2], types[h.split()[1]]) for h in header if h.startswith("property")]
    arr = np.frombuffer(data[end:], dtype=np.dtype(fields), count=n)
    pts = np.stack([arr["x"], arr["y"], arr["z"]], axis=1)
    rgb = np.stack([arr["red"], arr["green"], arr["blue"]], axis=1) if "red" in arr.dtype.names else None
    labels = arr["label"].copy() if "label" in arr.dtype.names else None
    return pts, rgb, labels


def bits(a):
    return np.ascontiguousarray(a, np.float32).view(np.uint32)


@pytest.fixture(scope="session")
def chair(scratch):
    pts, labels = make_chair()
    path = os.path.join(scratch, "chair.ply")
    write_ply_numpy(path, pts)
    return pts, labels, path


@pytest.fixture(scope="session")
def session(tiny):
    return blendedpc.Session(tiny)


def cli(*args):
    return subprocess.run([BIN, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_edit_equals_cli_byte_for_byte(tiny, chair, session, scratch):
    pts, _, path = chair
    out = os.path.join(scratch, "cli-edit")
    p = cli("edit", "--quiet", "--in", path, "--category", "chair", "--prompt", "shorter legs", "--part", "leg",
            "--seed", "3", "--models", tiny, "--out", out, *FAST_CLI)
    assert p.returncode == 0, p.stderr
    r = session.edit(pts, "shorter legs", category="chair", part="leg", seed=3, **FAST)
    cli_pts, cli_rgb, _ = read_ply_numpy(os.path.join(out, "output.ply"))
    assert r.points.dtype == np.float32 and r.points.shape == cli_pts.shape
    assert np.array_equal(bits(r.points), bits(cli_pts))
    assert r.rgb.dtype == np.uint8 and np.array_equal(r.rgb, cli_rgb)
    # The same file, written by the module's writer, is byte-identical.
    mine = os.path.join(scratch, "module-output.ply")
    blendedpc.write_cloud(mine, r.points, r.rgb)
    with open(mine, "rb") as a, open(os.path.join(out, "output.ply"), "rb") as b:
        assert a.read() == b.read()
    # The copy pass and the mask (masked.ply's label 1 = edited).
    copy_pts, _, _ = read_ply_numpy(os.path.join(out, "copy.ply"))
    assert np.array_equal(bits(r.copy), bits(copy_pts))
    _, _, masked_labels = read_ply_numpy(os.path.join(out, "masked.ply"))
    assert np.array_equal(r.mask, masked_labels == 1)
    meta = json.load(open(os.path.join(out, "metadata.json")))
    for k in ("prompt", "category", "parts", "t_r", "steps", "seed", "points_sha256", "transition_step", "upsampled"):
        assert r.metadata[k] == meta[k], k
    assert r.mask.dtype == np.bool_ and r.mask.shape == (meta["points"],)
    assert r.points.shape[0] == meta["points_output"]
    assert np.array_equal(bits(r.points[:meta["points"]]), bits(r.base))
    # edit_file reads the file as the CLI does: the same points again.
    f = session.edit_file(path, "shorter legs", category="chair", part="leg", seed=3, **FAST)
    assert np.array_equal(bits(f.points), bits(cli_pts))


def test_labels_and_mask_inputs(chair, session):
    pts, labels, _ = chair
    a = session.edit(pts, "shorter legs", category="chair", part="leg", labels=labels, **BASE)
    assert a.part_source == "--part"
    # The edited points are exactly the sampled points labelled leg.
    assert np.array_equal(a.mask, labels[a.sample_indices] == 2)
    b = session.edit(pts, "shorter legs", category="chair", mask=(labels == 2).astype(np.uint8), **BASE)
    assert b.part_source == "--mask"
    assert np.array_equal(bits(a.points), bits(b.points))


def test_bad_arrays(chair, session):
    pts, _, _ = chair
    with pytest.raises(ValueError, match=r"points: expected an array of shape \(N, 3\), got shape \(3000, 2\)"):
        session.edit(pts[:, :2], "shorter legs", category="chair")
    with pytest.raises(ValueError, match="shape"):
        session.edit(pts.reshape(-1), "shorter legs", category="chair")
    bad = pts.copy()
    bad[7, 1] = np.nan
    with pytest.raises(blendedpc.InputError, match="point 7"):
        session.edit(bad, "shorter legs", category="chair")
    bad[7, 1] = np.inf
    with pytest.raises(ValueError, match="point 7"):
        session.edit(bad, "shorter legs", category="chair")
    with pytest.raises(ValueError, match="expected numbers"):
        session.edit(np.array([["a", "b", "c"]] * 10), "shorter legs", category="chair")
    with pytest.raises(ValueError, match="rgb"):
        session.edit(pts, "shorter legs", category="chair", rgb=np.zeros((3000, 3), np.float32))
    with pytest.raises(ValueError, match="rgb"):
        session.edit(pts, "shorter legs", category="chair", rgb=np.full((3000, 3), 300, np.int32))
    with pytest.raises(ValueError, match="mask"):
        session.edit(pts, "shorter legs", category="chair", mask=np.ones(10, np.int32))


def test_noncontiguous_and_float64_are_converted(chair, session, scratch):
    pts, _, _ = chair
    ref = session.edit(pts, "shorter legs", category="chair", part="leg", **BASE)
    # A strided float64 view: copied and converted to float32, the same edit.
    wide = np.zeros((3000, 6), np.float64)
    wide[:, ::2] = pts
    view = wide[:, ::2]
    assert not view.flags.c_contiguous and view.dtype == np.float64
    r = session.edit(view, "shorter legs", category="chair", part="leg", **BASE)
    assert np.array_equal(bits(r.points), bits(ref.points))
    assert np.array_equal(wide[:, ::2], pts)  # the caller's array is not modified
    # Fortran order and integers go through the same conversion (checked on the cheaper writer).
    want = os.path.join(scratch, "c-order.ply")
    blendedpc.write_cloud(want, pts)
    for i, other in enumerate([np.asfortranarray(pts), pts[::-1][::-1]]):
        got = os.path.join(scratch, "converted-%d.ply" % i)
        blendedpc.write_cloud(got, other)
        assert open(got, "rb").read() == open(want, "rb").read()
    ints = np.arange(30, dtype=np.int64).reshape(10, 3)
    blendedpc.write_cloud(os.path.join(scratch, "ints.ply"), ints)
    back, _, _ = blendedpc.read_cloud(os.path.join(scratch, "ints.ply"))
    assert np.array_equal(back, ints.astype(np.float32))


def test_two_threads_two_sessions(tiny, chair, session):
    pts, _, _ = chair
    jobs = [("shorter legs", "leg"), ("a taller back", "back")]
    want = []
    for prompt, part in jobs:  # one after the other (the shared session's copy pass is cached)
        want.append(session.edit(pts, prompt, category="chair", part=part, **BASE).points)
    got = [None, None]
    errors = []

    def work(i):
        try:
            s = blendedpc.Session(tiny)
            got[i] = s.edit(pts, jobs[i][0], category="chair", part=jobs[i][1], **BASE).points
        except Exception as e:  # reported below
            errors.append(e)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    for g, w in zip(got, want):
        assert np.array_equal(bits(g), bits(w))


def test_progress_and_callback_errors(tiny, chair):
    pts, _, _ = chair
    session = blendedpc.Session(tiny)  # a fresh one: no copy pass cached
    calls = []
    session.edit(pts, "thicker legs", category="chair", part="leg", progress=lambda s, t: calls.append((s, t)),
                 **FAST)
    # Stages: copy pass (4 steps), edit pass (t_r = 2), upsample (2), each counting from 0 to its total.
    totals = [t for s, t in calls if s == 0]
    assert totals == [4, 2, 2]
    assert all(0 <= s <= t for s, t in calls) and calls[-1] == (2, 2)
    assert len(calls) == (4 + 1) + (2 + 1) + (2 + 1)

    def boom(step, total):
        if step == 2:
            raise KeyError("stop here")

    with pytest.raises(KeyError, match="stop here"):
        session.edit(pts, "wider legs", category="chair", part="leg", progress=boom, **BASE)


def test_cancel_from_another_thread(tiny, chair):
    pts, _, _ = chair
    s = blendedpc.Session(tiny)
    started = threading.Event()

    def progress(step, total):
        started.set()
        if step >= 1:
            # Give the other thread the GIL; cancel() lands before the next step.
            threading.Event().wait(0.05)

    def canceller():
        started.wait(30)
        s.cancel()

    t = threading.Thread(target=canceller)
    t.start()
    with pytest.raises(blendedpc.Cancelled, match="cancelled"):
        s.edit(pts, "shorter legs", category="chair", part="leg", progress=progress, steps=64, t_r=20,
               upsample=False)
    t.join()
    assert issubclass(blendedpc.Cancelled, RuntimeError)
    r = s.edit(pts, "shorter legs", category="chair", part="leg", **BASE)  # later calls run
    assert r.points.shape[1] == 3


def test_errors_have_the_cli_messages(tiny, chair, scratch):
    pts, _, path = chair
    missing = os.path.join(scratch, "no-models")
    p = cli("edit", "--quiet", "--in", path, "--category", "chair", "--prompt", "shorter legs", "--part", "leg",
            "--models", missing, "--out", os.path.join(scratch, "never"))
    assert p.returncode == 2
    cli_msg = p.stderr.strip().splitlines()[0].removeprefix("blendedpc: error: ")
    with pytest.raises(ValueError) as e:
        blendedpc.Session(missing).edit(pts, "shorter legs", category="chair", part="leg")
    assert str(e.value) == cli_msg
    p = cli("edit", "--quiet", "--in", path, "--category", "sofa", "--prompt", "shorter legs",
            "--models", tiny, "--out", os.path.join(scratch, "never"))
    assert p.returncode == 2
    cli_msg = p.stderr.strip().splitlines()[0].removeprefix("blendedpc: error: ")
    with pytest.raises(ValueError) as e:
        blendedpc.Session(tiny).edit(pts, "shorter legs", category="sofa")
    assert str(e.value) == cli_msg


def test_segment_equals_cli(tiny, chair, session, scratch):
    pts, _, path = chair
    out = os.path.join(scratch, "seg.ply")
    p = cli("segment", "--quiet", "--in", path, "--category", "chair", "--models", tiny, "--out", out)
    assert p.returncode == 0, p.stderr
    _, _, cli_labels = read_ply_numpy(out)
    labels = session.segment(pts, "chair")
    assert labels.dtype == np.int32 and np.array_equal(labels, cli_labels)
    assert blendedpc.Session.part_names("chair")[:3] == ["back", "seat", "leg"]


def test_metrics(tiny, chair, scratch):
    pts, labels, path = chair
    # Chamfer by hand: a = {0}, b = {(1,0,0), (0,2,0)}: dist_a = [1], dist_b = [1, 4]; (1 + 5) / 3 = 2.
    a = np.zeros((1, 3), np.float32)
    b = np.array([[1, 0, 0], [0, 2, 0]], np.float32)
    assert blendedpc.chamfer(a, b) == pytest.approx(2.0, abs=0)
    moved = pts.copy()
    moved[labels == 2, 1] *= 0.5
    mpath = os.path.join(scratch, "moved.ply")
    write_ply_numpy(mpath, moved)
    mask = (labels == 2).astype(np.int32)
    mask_path = os.path.join(scratch, "mask.txt")
    np.savetxt(mask_path, mask, fmt="%d")
    p = cli("metrics", "--source", path, "--edited", mpath, "--mask", mask_path, "--models", tiny, "--json")
    assert p.returncode == 0, p.stderr
    m = json.loads(p.stdout)
    assert blendedpc.gd(pts, moved) == m["gd"]["x1000"]
    assert blendedpc.lgd(pts, moved, mask) == m["lgd"]["x1000"]
    # Only the legs moved: outside them nothing changed.
    assert blendedpc.lgd(pts, moved, mask, points=0) == 0.0
    assert blendedpc.gd(pts, moved, points=0) > 0


def read_mesh_ply_numpy(path):
    """Vertices (float xyz, optional uchar rgb) and triangle faces of a binary PLY mesh as blendedpc writes it."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode().splitlines()
    nv = int([h for h in header if h.startswith("element vertex")][0].split()[2])
    nf = int([h for h in header if h.startswith("element face")][0].split()[2])
    face_at = [i for i, h in enumerate(header) if h.startswith("element face")][0]
    types = {"float": "<f4", "uchar": "u1"}
    fields = [(h.split()[2], types[h.split()[1]]) for h in header[:face_at] if h.startswith("property")]
    vdt = np.dtype(fields)
    v = np.frombuffer(data[end:], dtype=vdt, count=nv)
    faces = np.frombuffer(data[end + nv * vdt.itemsize:], dtype=np.dtype([("n", "u1"), ("v", "<i4", 3)]), count=nf)
    assert (faces["n"] == 3).all()
    return np.stack([v["x"], v["y"], v["z"]], axis=1), faces["v"]


def test_mesh_equals_cli(tiny, chair, session, scratch):
    if not os.path.exists(os.path.join(tiny, "sdf.safetensors")):
        pytest.skip("the tiny models have no sdf.safetensors")
    pts, _, path = chair
    out = os.path.join(scratch, "mesh.ply")
    p = cli("mesh", "--quiet", "--in", path, "--out", out, "--grid", "12", "--models", tiny)
    assert p.returncode == 0, p.stderr
    cli_v, cli_f = read_mesh_ply_numpy(out)
    calls = []
    v, f, _ = session.mesh(pts, grid=12, progress=lambda s, t: calls.append((s, t)))
    assert np.array_equal(bits(v), bits(cli_v))
    assert f.dtype == np.int32 and np.array_equal(f, cli_f)
    assert calls and calls[-1][0] == calls[-1][1]


def test_generate_equals_cli(tiny, session, scratch):
    out = os.path.join(scratch, "cli-generate")
    p = cli("generate", "--quiet", "--prompt", "a round table", "--seed", "2", "--steps", "3", "--upsample-steps", "2",
            "--models", tiny, "--out", out)
    assert p.returncode == 0, p.stderr
    cli_pts, cli_rgb, _ = read_ply_numpy(os.path.join(out, "output.ply"))
    pts, rgb = session.generate("a round table", seed=2, steps=3, upsample_steps=2)
    assert np.array_equal(bits(pts), bits(cli_pts))
    assert np.array_equal(rgb, cli_rgb)
