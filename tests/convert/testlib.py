"""Shared pieces of the converter round-trip tests (label `convert`).

Each test builds a random-initialised checkpoint in the real upstream container
format, runs scripts/convert.py on it, runs tools/bpc-forward (the project's C++
loaders) on the converted file, and compares with the same network in PyTorch.
The PyTorch networks (models.py) are the project's own, written from the upstream sources' facts.
"""
import argparse
import json
import os
import struct
import subprocess
import sys
import tempfile
import time
from collections import OrderedDict

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
CONVERT = os.path.join(ROOT, "scripts", "convert.py")
PYTHON = "/usr/bin/python3"

# An exit status a bpc-forward without the loader for a kind may use: forward() returns None.
UNSUPPORTED = 3


def parse_args():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bpc-forward", required=True, help="path of the bpc-forward executable")
    ap.add_argument("--blendedpc", default="", help="path of the blendedpc CLI (get-models test)")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder")
    return ap.parse_args()


class Checks:
    """Collects named checks; prints each achieved error; exit status 1 on any failure."""

    def __init__(self, name):
        self.name = name
        self.failures = []
        self.t0 = time.time()

    def close(self, label, got, ref, rel=1e-4):
        got = np.asarray(got, np.float64)
        ref = np.asarray(ref, np.float64)
        if got.shape != ref.shape:
            self.fail("%s: shape %s, expected %s" % (label, got.shape, ref.shape))
            return
        err = float(np.max(np.abs(got - ref))) if got.size else 0.0
        scale = max(1.0, float(np.max(np.abs(ref))) if ref.size else 1.0)
        ok = err <= rel * scale
        print("  %-44s max|d| %.3g  (rel %.3g of scale %.3g, limit %.1g)  %s"
              % (label, err, err / scale, scale, rel, "ok" if ok else "FAIL"))
        if not ok:
            self.failures.append(label)

    def equal(self, label, got, ref):
        ok = np.array_equal(np.asarray(got), np.asarray(ref))
        print("  %-44s %s" % (label, "equal" if ok else "DIFFERENT"))
        if not ok:
            self.failures.append(label)

    def true(self, label, cond, detail=""):
        print("  %-44s %s%s" % (label, "ok" if cond else "FAIL", (" (" + detail + ")") if detail else ""))
        if not cond:
            self.failures.append(label)

    def fail(self, label):
        print("  FAIL: " + label)
        self.failures.append(label)

    def finish(self):
        dt = time.time() - self.t0
        if self.failures:
            print("%s: %d check(s) failed: %s (%.1f s)" % (self.name, len(self.failures), ", ".join(self.failures), dt))
            sys.exit(1)
        print("%s: all checks passed (%.1f s)" % (self.name, dt))
        sys.exit(0)


def run(cmd, expect=0, quiet=False):
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if not quiet or (expect is not None and p.returncode != expect):
        out = (p.stdout + p.stderr).strip()
        if out:
            print("    $ " + " ".join(os.path.basename(c) if i == 0 else c for i, c in enumerate(cmd[:6]))
                  + (" ..." if len(cmd) > 6 else ""))
            print("    " + out.replace("\n", "\n    "))
    if expect is not None and p.returncode != expect:
        raise SystemExit("command exited %d, expected %d: %s" % (p.returncode, expect, " ".join(cmd)))
    return p


class _Result:
    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


_convert_module = None


def convert(*argv, expect=0, quiet=False, subprocess_=False):
    """Runs scripts/convert.py. In this process by default (importing torch per call costs
    seconds on a loaded machine); subprocess_=True runs the real command line."""
    argv = [str(a) for a in argv]
    if subprocess_:
        return run([PYTHON, CONVERT] + argv, expect=expect, quiet=quiet)
    global _convert_module
    if _convert_module is None:
        import importlib.util
        spec = importlib.util.spec_from_file_location("bpc_convert", CONVERT)
        _convert_module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(_convert_module)
    import contextlib
    import io
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = _convert_module.main(argv)
        except SystemExit as e:  # argparse usage errors
            rc = e.code if isinstance(e.code, int) else 1
    p = _Result(rc, out.getvalue(), err.getvalue())
    if not quiet or rc != expect:
        text = (p.stdout + p.stderr).strip()
        if text:
            print("    $ convert.py " + " ".join(argv[:4]) + (" ..." if len(argv) > 4 else ""))
            print("    " + text.replace("\n", "\n    "))
    if expect is not None and rc != expect:
        raise SystemExit("convert.py exited %s, expected %d: %s" % (rc, expect, " ".join(argv)))
    return p


# --- safetensors (test-side, independent of the converter's writer) --------------------------

_DT = {"F32": "<f4", "F16": "<f2", "F64": "<f8", "I64": "<i8", "I32": "<i4", "U8": "u1", "BOOL": "?"}
_DT_INV = {np.dtype("float32"): "F32", np.dtype("float16"): "F16", np.dtype("float64"): "F64",
           np.dtype("int64"): "I64", np.dtype("int32"): "I32", np.dtype("uint8"): "U8"}


def save_safetensors(path, tensors, metadata=None):
    header = OrderedDict()
    blobs, off = [], 0
    for k, v in tensors.items():
        v = np.ascontiguousarray(v)
        b = v.astype(v.dtype.newbyteorder("<")).tobytes()
        header[k] = {"dtype": _DT_INV[v.dtype], "shape": list(v.shape), "data_offsets": [off, off + len(b)]}
        blobs.append(b)
        off += len(b)
    if metadata:
        header["__metadata__"] = metadata
    h = json.dumps(header).encode()
    h += b" " * ((8 - len(h) % 8) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(h)) + h)
        for b in blobs:
            f.write(b)


def load_safetensors(path):
    with open(path, "rb") as f:
        raw = f.read()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8:8 + n])
    meta = header.pop("__metadata__", {})
    out = OrderedDict()
    for k, info in header.items():
        b, e = info["data_offsets"]
        if info["dtype"] == "BF16":
            a = (np.frombuffer(raw[8 + n + b:8 + n + e], "<u2").astype(np.uint32) << 16).view("<f4")
        else:
            a = np.frombuffer(raw[8 + n + b:8 + n + e], _DT[info["dtype"]])
        out[k] = a.reshape(info["shape"])
    return out, meta


def forward(bpc_forward, kind, model, inputs, outdir, tag):
    """Runs bpc-forward; returns its outputs, or None when the build has no loader for `kind`."""
    inp = os.path.join(outdir, "%s.inputs.safetensors" % tag)
    out = os.path.join(outdir, "%s.outputs.safetensors" % tag)
    save_safetensors(inp, inputs)
    t0 = time.time()
    p = run([bpc_forward, kind, model, inp, out], expect=None, quiet=True)
    if p.returncode == UNSUPPORTED:
        print("    " + p.stderr.strip())
        return None
    if p.returncode != 0:
        raise SystemExit("bpc-forward %s failed (%d): %s" % (kind, p.returncode, (p.stdout + p.stderr).strip()))
    print("    bpc-forward %s: %.2f s" % (kind, time.time() - t0))
    return load_safetensors(out)[0]


def tempdir(args, name):
    d = tempfile.mkdtemp(prefix="bpc-convert-%s-" % name)
    return d


def config_of(path):
    _, meta = load_safetensors(path)
    return meta.get("kind"), json.loads(meta.get("config", "{}"))
