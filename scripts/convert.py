#!/usr/bin/python3
"""Convert the released checkpoints a user holds into blendedpc weight files.

Each subcommand reads one upstream file (or folder) and writes one safetensors
file in the project's convention (docs/architecture.md "Weight
files"): tensor names are the upstream PyTorch state_dict keys, and
__metadata__ = {"format": "blendedpc", "kind": ..., "config": "<json>"}.

  bpcdiff CKPT --category C       BlendedPC / BPCDiff Lightning .ckpt -> inpaint-e-<C>.safetensors
  pointe PT                       Point-E upsample_40m.pt -> upsampler.safetensors,
                                  base_40m_textvec.pt -> pointe-base40m-textvec.safetensors
  pointe-sdf PT                   Point-E sdf.pt (CrossAttentionPointCloudSDFModel) -> sdf.safetensors
  clip PT-or-HF-DIR --tower T     OpenAI CLIP TorchScript .pt or a Hugging Face openai/clip-vit-*
                                  folder -> clip-vit-l14-text.safetensors / clip-vit-b32.safetensors
  pointnet-onnx ONNX --category C ailia's fxia22 PointNet <category>_100.onnx -> pointnet-seg-<C>.safetensors
  pointnet-cls PT                 ShapeTalk's PointNet classifier (best_model.pkl) -> pointnet-cls-shapetalk.safetensors
  changeit3d-partseg PTH          ChangeIt3D's shape-part predictor best_seg_model_<class>.pth
                                  -> changeit3d-partseg-<class>.safetensors

Every subcommand takes --out PATH (a file, or an existing directory where the
conventional name is used) and --dtype f32|f16|bf16. Files are written
atomically (a temporary file in the same folder, then os.replace).

Only /usr/bin/python3 with torch, numpy (and onnx for pointnet-onnx) is needed;
nothing here runs at inference.
"""
import argparse
import gzip
import hashlib
import io
import json
import os
import pickle
import re
import struct
import sys
import tempfile
import zipfile
from collections import OrderedDict

import numpy as np

FORMAT = "blendedpc"
CONVERTER_VERSION = 1


class ConvertError(Exception):
    """A problem with the input: printed as 'convert.py: error: ...', exit 2."""


def log(msg):
    print(msg, file=sys.stderr)


# ---------------------------------------------------------------------------------------------
# safetensors writing / reading (the fixtures' byte layout)

_NP_TO_ST = {np.dtype("float32"): "F32", np.dtype("float16"): "F16", np.dtype("float64"): "F64",
             np.dtype("int64"): "I64", np.dtype("int32"): "I32", np.dtype("int16"): "I16",
             np.dtype("int8"): "I8", np.dtype("uint8"): "U8", np.dtype("bool"): "BOOL"}
_ST_TO_NP = {"F32": "<f4", "F16": "<f2", "F64": "<f8", "I64": "<i8", "I32": "<i4", "I16": "<i2",
             "I8": "i1", "U8": "u1", "BOOL": "?"}


def f32_to_bf16_bits(a):
    """float32 -> bfloat16 bit patterns (uint16), round to nearest even; NaN kept quiet."""
    u = np.ascontiguousarray(a, dtype="<f4").view("<u4").astype(np.uint64)
    rounded = ((u + 0x7FFF + ((u >> 16) & 1)) >> 16).astype(np.uint16)
    nan = np.isnan(np.asarray(a, dtype=np.float32))
    rounded[nan] = 0x7FC0
    return rounded


def encode_tensor(arr, dtype):
    """(safetensors dtype, contiguous little-endian array) of one tensor; floats stored as `dtype`."""
    arr = np.asarray(arr)
    if arr.dtype.kind == "f":
        if dtype == "f16":
            a = np.ascontiguousarray(arr, dtype="<f2")
            if not np.all(np.isfinite(a[np.isfinite(arr)])):
                raise ConvertError("a tensor overflows float16; use --dtype f32 or bf16")
            return "F16", a
        if dtype == "bf16":
            return "BF16", f32_to_bf16_bits(arr.astype(np.float32))
        return "F32", np.ascontiguousarray(arr, dtype="<f4")
    st = _NP_TO_ST.get(arr.dtype)
    if st is None:
        raise ConvertError("unsupported array dtype %s" % arr.dtype)
    return st, np.ascontiguousarray(arr, dtype=arr.dtype.newbyteorder("<"))


def safetensors_bytes(tensors, metadata, dtype="f32"):
    """Header JSON (spaces to a multiple of 8) + contiguous data, in insertion order."""
    header = OrderedDict()
    blobs = []
    offset = 0
    for name, arr in tensors.items():
        st, b = encode_tensor(arr, dtype)
        header[name] = {"dtype": st, "shape": [int(s) for s in np.shape(arr)],
                        "data_offsets": [offset, offset + b.nbytes]}
        blobs.append(b)
        offset += b.nbytes
    header["__metadata__"] = OrderedDict((str(k), str(v)) for k, v in metadata.items())
    h = json.dumps(header, separators=(",", ":")).encode("utf-8")
    h += b" " * ((8 - len(h) % 8) % 8)
    return struct.pack("<Q", len(h)) + h, blobs


def write_atomically(path, header, blobs):
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".%s." % os.path.basename(path), suffix=".tmp", dir=d)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(header)
            for b in blobs:
                if b.nbytes:
                    f.write(memoryview(b.reshape(-1)).cast("B"))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def read_safetensors(path):
    """(OrderedDict name -> np.ndarray float32/int, metadata dict). BF16 widened to float32."""
    with open(path, "rb") as f:
        raw = f.read()
    if len(raw) < 8:
        raise ConvertError("%s: too short for a safetensors file" % path)
    (n,) = struct.unpack("<Q", raw[:8])
    if 8 + n > len(raw):
        raise ConvertError("%s: header length %d exceeds the file size" % (path, n))
    try:
        header = json.loads(raw[8:8 + n].decode("utf-8"), object_pairs_hook=OrderedDict)
    except ValueError as e:
        raise ConvertError("%s: header is not JSON (%s)" % (path, e))
    meta = header.pop("__metadata__", {}) or {}
    data = memoryview(raw)[8 + n:]
    out = OrderedDict()
    for name, info in sorted(header.items(), key=lambda kv: kv[1]["data_offsets"][0]):
        b, e = info["data_offsets"]
        dt = info["dtype"]
        if dt == "BF16":
            u = np.frombuffer(data[b:e], dtype="<u2").astype(np.uint32) << 16
            arr = u.view("<f4")
        elif dt in _ST_TO_NP:
            arr = np.frombuffer(data[b:e], dtype=_ST_TO_NP[dt])
        else:
            raise ConvertError("%s: tensor '%s' has unsupported dtype %s" % (path, name, dt))
        out[name] = arr.reshape(info["shape"]).copy()
    return out, dict(meta)


def sha256_file(path, chunk=1 << 22):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while True:
            b = f.read(chunk)
            if not b:
                break
            h.update(b)
    return h.hexdigest()


# ---------------------------------------------------------------------------------------------
# Loading PyTorch pickles without the upstream packages

def _torch():
    try:
        import torch  # noqa: F401
    except ImportError:
        raise ConvertError("PyTorch is needed to read .pt/.ckpt files: run scripts/setup.sh "
                           "(Debian python3-torch) and use /usr/bin/python3")
    import torch
    return torch


class _StubPickleModule:
    """A pickle module for torch.load whose Unpickler replaces classes it cannot import
    (Lightning, changeit3d, ...) by permissive stand-ins, so a checkpoint holding whole
    pickled objects can be read without the packages that defined them. A stand-in
    derives from torch.nn.Module: an unpickled module keeps its _parameters/_modules
    and state_dict() works on it."""

    def __init__(self):
        torch = _torch()
        self.stubbed = set()
        stubbed = self.stubbed

        class Stub(torch.nn.Module):
            def __setitem__(self, k, v):
                self.__dict__.setdefault("_stub_items", {})[k] = v

            def append(self, v):
                self.__dict__.setdefault("_stub_list", []).append(v)

            def extend(self, vs):
                self.__dict__.setdefault("_stub_list", []).extend(vs)

            def __setstate__(self, state):
                if isinstance(state, tuple) and len(state) == 2:  # (dict, slots)
                    state = dict(state[0] or {}, **(state[1] or {}))
                if isinstance(state, dict):
                    self.__dict__.update(state)
                    for attr in ("_parameters", "_buffers", "_modules"):
                        self.__dict__.setdefault(attr, OrderedDict())
                    for attr in ("_non_persistent_buffers_set",):
                        self.__dict__.setdefault(attr, set())
                    for attr in ("_forward_hooks", "_forward_pre_hooks", "_backward_hooks",
                                 "_state_dict_hooks", "_load_state_dict_pre_hooks",
                                 "_load_state_dict_post_hooks"):
                        self.__dict__.setdefault(attr, OrderedDict())
                    self.__dict__.setdefault("training", False)
                    self.__dict__.setdefault("_is_full_backward_hook", None)

        self._cache = {}

        class Unpickler(pickle.Unpickler):
            def find_class(inner, module, name):
                try:
                    return super().find_class(module, name)
                except (ImportError, AttributeError):
                    key = (module, name)
                    if key not in self._cache:
                        self._cache[key] = type(name, (Stub,), {"__module__": module})
                        stubbed.add("%s.%s" % key)
                    return self._cache[key]

        self.Unpickler = Unpickler

    def load(self, f, **kw):
        return self.Unpickler(f, **kw).load()


def is_torchscript_archive(path):
    if not zipfile.is_zipfile(path):
        return False
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
    return any(n.endswith("/constants.pkl") or "/code/" in n for n in names)


def torch_load(path):
    """torch.load on CPU; unknown classes become stand-ins (reported)."""
    torch = _torch()
    import torch.serialization as ser
    import types
    mod = _StubPickleModule()
    # Some torch builds (Debian's 1.13) ignore torch.load's pickle_module argument and use
    # the module-global 'pickle' of torch.serialization, so swap that for the call.
    proxy = types.ModuleType("pickle")
    proxy.__dict__.update({k: v for k, v in vars(pickle).items() if not k.startswith("__")})
    proxy.Unpickler = mod.Unpickler
    proxy.load = mod.load
    saved = ser.pickle
    ser.pickle = proxy
    try:
        obj = torch.load(path, map_location="cpu", pickle_module=proxy)
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError, zipfile.BadZipFile) as e:
        raise ConvertError("%s: not a PyTorch file torch.load can read (%s)" % (path, str(e).splitlines()[0]))
    finally:
        ser.pickle = saved
    if mod.stubbed:
        log("note: read without their packages: %s" % ", ".join(sorted(mod.stubbed)))
    return obj


def to_numpy_state(sd, where):
    """{name: tensor} -> OrderedDict name -> np.ndarray (float32 for floating tensors)."""
    torch = _torch()
    out = OrderedDict()
    for k, v in sd.items():
        if isinstance(v, torch.Tensor):
            v = v.detach().cpu()
            if v.is_floating_point():
                v = v.float()
            out[str(k)] = v.numpy()
        elif isinstance(v, np.ndarray):
            out[str(k)] = v
        else:
            raise ConvertError("%s: entry '%s' is a %s, not a tensor" % (where, k, type(v).__name__))
    return out


def module_state_dict(obj):
    """The state dict of a (stand-in) nn.Module, or None."""
    torch = _torch()
    if isinstance(obj, torch.nn.Module):
        return obj.state_dict()
    return None


def looks_like_state_dict(obj):
    torch = _torch()
    return isinstance(obj, dict) and len(obj) > 0 and all(isinstance(v, torch.Tensor) for v in obj.values())


# ---------------------------------------------------------------------------------------------
# Checking a state dict against the expected names and shapes

def check_expected(sd, expected, where, what):
    """expected: OrderedDict name -> shape. Returns (ordered tensors, extras). Missing or
    mis-shaped tensors are an error listing all of them."""
    missing, wrong = [], []
    out = OrderedDict()
    for name, shape in expected.items():
        if name not in sd:
            missing.append(name)
            continue
        s = tuple(np.shape(sd[name]))
        if s != tuple(shape):
            wrong.append("%s has shape %s, expected %s" % (name, list(s), list(shape)))
            continue
        out[name] = sd[name]
    if missing or wrong:
        lines = []
        if missing:
            lines.append("%d missing tensor(s): %s%s" % (len(missing), ", ".join(missing[:8]),
                                                        " ..." if len(missing) > 8 else ""))
        lines.extend(wrong[:8])
        raise ConvertError("%s: not a complete %s checkpoint:\n  %s" % (where, what, "\n  ".join(lines)))
    extras = [k for k in sd if k not in expected]
    return out, extras


def count_blocks(sd, prefix):
    n = 0
    while any(k.startswith("%s.%d." % (prefix, n)) for k in sd):
        n += 1
    return n


def dim(sd, name, axis, where, what):
    if name not in sd:
        raise ConvertError("%s: no tensor '%s': not a %s checkpoint" % (where, name, what))
    return int(np.shape(sd[name])[axis])


def param_count(tensors):
    return int(sum(int(np.prod(np.shape(v))) for v in tensors.values()))


# ---------------------------------------------------------------------------------------------
# Point-E / Inpaint-E name lists (point_e/models/transformer.py; BlendedPC
# create_control_layers)

def trunk_head(w):
    return [("time_embed.c_fc.weight", (4 * w, w)), ("time_embed.c_fc.bias", (4 * w,)),
            ("time_embed.c_proj.weight", (w, 4 * w)), ("time_embed.c_proj.bias", (w,)),
            ("ln_pre.weight", (w,)), ("ln_pre.bias", (w,))]


def plain_block(p, w):
    # BlendedPC's restructured block registers attn.c_proj before attn.c_qkv (BlendedPC transformer.py);
    # the order only affects the file layout, names are the same as upstream Point-E.
    return [(p + ".attn.c_proj.weight", (w, w)), (p + ".attn.c_proj.bias", (w,)),
            (p + ".attn.c_qkv.weight", (3 * w, w)), (p + ".attn.c_qkv.bias", (3 * w,)),
            (p + ".ln_1.weight", (w,)), (p + ".ln_1.bias", (w,)),
            (p + ".mlp.c_fc.weight", (4 * w, w)), (p + ".mlp.c_fc.bias", (4 * w,)),
            (p + ".mlp.c_proj.weight", (w, 4 * w)), (p + ".mlp.c_proj.bias", (w,)),
            (p + ".ln_2.weight", (w,)), (p + ".ln_2.bias", (w,))]


def ctrl_block(p, w, t):
    return [(p + ".attn.c_proj.weight", (w, w)), (p + ".attn.c_proj.bias", (w,)),
            (p + ".attn.c_kv.weight", (2 * w, w)), (p + ".attn.c_kv.bias", (2 * w,)),
            (p + ".attn.c_q1.weight", (w, w)), (p + ".attn.c_q1.bias", (w,)),
            (p + ".attn.c_q2.weight", (w, w)), (p + ".attn.c_q2.bias", (w,)),
            (p + ".attn.zero_conv.weight", (t, t, 1)), (p + ".attn.zero_conv.bias", (t,)),
            (p + ".ln_1.weight", (w,)), (p + ".ln_1.bias", (w,)),
            (p + ".mlp.c_fc.weight", (4 * w, w)), (p + ".mlp.c_fc.bias", (4 * w,)),
            (p + ".mlp.c_proj.weight", (w, 4 * w)), (p + ".mlp.c_proj.bias", (w,)),
            (p + ".ln_2.weight", (w,)), (p + ".ln_2.bias", (w,)),
            (p + ".ln1_guidance.weight", (w,)), (p + ".ln1_guidance.bias", (w,))]


def trunk_tail(w, in_ch, out_ch):
    return [("ln_post.weight", (w,)), ("ln_post.bias", (w,)),
            ("input_proj.weight", (w, in_ch)), ("input_proj.bias", (w,)),
            ("output_proj.weight", (out_ch, w)), ("output_proj.bias", (out_ch,))]


def inpaint_e_expected(w, layers, n_points, clip_dim=768, in_ch=6, out_ch=12, plain=True):
    t = n_points + 2
    e = trunk_head(w)
    if plain:
        for i in range(layers):
            e += plain_block("backbone.resblocks.%d" % i, w)
    for i in range(layers):
        e += ctrl_block("backbone.ctrl_resblocks.%d" % i, w, t)
    e += trunk_tail(w, in_ch, out_ch)
    e += [("clip_embed.weight", (w, clip_dim)), ("clip_embed.bias", (w,))]
    return OrderedDict(e)


def pointe_base_expected(w, layers, clip_dim=768, in_ch=6, out_ch=12):
    e = trunk_head(w)
    for i in range(layers):
        e += plain_block("backbone.resblocks.%d" % i, w)
    e += trunk_tail(w, in_ch, out_ch)
    e += [("clip_embed.weight", (w, clip_dim)), ("clip_embed.bias", (w,))]
    return OrderedDict(e)


def upsampler_expected(w, layers, grid_dim=1024, in_ch=6, out_ch=12):
    e = [("channel_scales", (in_ch,)), ("channel_biases", (in_ch,))] + trunk_head(w)
    for i in range(layers):
        e += plain_block("backbone.resblocks.%d" % i, w)
    e += trunk_tail(w, in_ch, out_ch)
    e += [("cond_point_proj.weight", (w, in_ch)), ("cond_point_proj.bias", (w,)),
          ("clip_embed.0.weight", (grid_dim,)), ("clip_embed.0.bias", (grid_dim,)),
          ("clip_embed.1.weight", (w, grid_dim)), ("clip_embed.1.bias", (w,))]
    return OrderedDict(e)


def resolve_heads(args_heads, width, where):
    # Point-E's head dim is 64 in every config (point_e/models/configs.py), so heads = width / 64
    # unless told; the state dict itself does not record it.
    heads = args_heads if args_heads else width // 64
    if heads <= 0 or width % heads:
        raise ConvertError("%s: %d heads do not divide the width %d; pass --heads" % (where, heads, width))
    return heads


BPCDIFF_CATEGORIES = ("airplane", "cap", "chair", "guitar", "knife", "lamp", "skateboard", "table")


def cmd_bpcdiff(args):
    where = args.ckpt
    obj = torch_load(args.ckpt)
    if not isinstance(obj, dict):
        raise ConvertError("%s: expected a Lightning checkpoint (a dict with 'state_dict'), found a %s"
                           % (where, type(obj).__name__))
    if "state_dict" in obj and isinstance(obj["state_dict"], dict):
        sd_all = obj["state_dict"]
        others = [k for k in obj if k != "state_dict"]
        if others:
            log("checkpoint entries besides state_dict (ignored): %s" % ", ".join(map(str, others)))
    elif looks_like_state_dict(obj):
        sd_all = obj
    else:
        raise ConvertError("%s: no 'state_dict' in the checkpoint: not a Lightning .ckpt" % where)
    prefix = "model."
    sd = OrderedDict((k[len(prefix):], v) for k, v in sd_all.items() if k.startswith(prefix))
    outside = [k for k in sd_all if not k.startswith(prefix)]
    if not sd:
        if "backbone.ctrl_resblocks.0.ln_1.weight" in sd_all:
            raise ConvertError("%s: the keys have no 'model.' prefix: this is a bare Inpaint-E state dict, "
                               "not a BlendedPC Lightning checkpoint" % where)
        if "channel_scales" in sd_all or "backbone.resblocks.0.ln_1.weight" in sd_all:
            raise ConvertError("%s: this is a plain Point-E checkpoint; use 'convert.py pointe'" % where)
        raise ConvertError("%s: no 'model.*' tensors: not a BlendedPC (BPCDiff) checkpoint" % where)
    if "backbone.ctrl_resblocks.0.ln_1.weight" not in sd:
        raise ConvertError("%s: no backbone.ctrl_resblocks: a Point-E model without BlendedPC's control "
                           "layers; use 'convert.py pointe' for Point-E checkpoints" % where)
    sd = to_numpy_state(sd, where)
    w = dim(sd, "ln_pre.weight", 0, where, "Inpaint-E")
    layers = count_blocks(sd, "backbone.ctrl_resblocks")
    t = dim(sd, "backbone.ctrl_resblocks.0.attn.zero_conv.weight", 0, where, "Inpaint-E")
    clip_dim = dim(sd, "clip_embed.weight", 1, where, "Inpaint-E")
    in_ch = dim(sd, "input_proj.weight", 1, where, "Inpaint-E")
    out_ch = dim(sd, "output_proj.weight", 0, where, "Inpaint-E")
    n_points = t - 2
    plain_present = count_blocks(sd, "backbone.resblocks")
    if plain_present not in (0, layers):
        raise ConvertError("%s: %d backbone.resblocks but %d backbone.ctrl_resblocks" % (where, plain_present, layers))
    keep_plain = bool(args.keep_unused) and plain_present > 0
    if args.keep_unused and plain_present == 0:
        log("--keep-unused: the checkpoint has no backbone.resblocks to keep")
    full = inpaint_e_expected(w, layers, n_points, clip_dim, in_ch, out_ch, plain=plain_present > 0)
    tensors, extras = check_expected(sd, full, where, "BlendedPC Inpaint-E")
    if extras or outside:
        log("extra tensors not converted (%d): %s" % (len(extras) + len(outside),
                                                   ", ".join((["model." + e for e in extras] + outside)[:12])))
    total_in = param_count(tensors)
    if not keep_plain:
        # The original Point-E blocks stay in the checkpoint but are never executed by the guided
        # forward (BlendedPC transformer.py); dropping them saves 151 MB.
        tensors = OrderedDict((k, v) for k, v in tensors.items() if not k.startswith("backbone.resblocks."))
    heads = resolve_heads(args.heads, w, where)
    config = OrderedDict([("width", w), ("layers", layers), ("heads", heads), ("n_points", n_points),
                          ("clip_dim", clip_dim), ("in_channels", in_ch), ("out_channels", out_ch),
                          ("category", args.category), ("plain_blocks", keep_plain),
                          ("source", os.path.basename(where))])
    log("checkpoint: %d tensors, %s parameters (Inpaint-E: width %d, %d layers, %d points)"
        % (len(full), format(total_in, ","), w, layers, n_points))
    return "inpaint-e", config, tensors, "inpaint-e-%s.safetensors" % args.category


def cmd_pointe(args):
    where = args.pt
    obj = torch_load(args.pt)
    if isinstance(obj, dict) and "state_dict" in obj and isinstance(obj["state_dict"], dict):
        if any(str(k).startswith("model.backbone.ctrl_resblocks") for k in obj["state_dict"]):
            raise ConvertError("%s: this is a BlendedPC Lightning checkpoint; use 'convert.py bpcdiff'" % where)
        raise ConvertError("%s: a Lightning checkpoint, not a Point-E .pt state dict" % where)
    if not looks_like_state_dict(obj):
        raise ConvertError("%s: expected a Point-E state dict ({name: tensor}), found a %s"
                           % (where, type(obj).__name__))
    sd = to_numpy_state(obj, where)
    if "backbone.ctrl_resblocks.0.ln_1.weight" in sd:
        raise ConvertError("%s: has BlendedPC control blocks (an Inpaint-E state dict); use 'convert.py bpcdiff'" % where)
    if "token_embedding.weight" in sd or "visual.conv1.weight" in sd:
        raise ConvertError("%s: this is a CLIP checkpoint; use 'convert.py clip'" % where)
    if "backbone.resblocks.0.attn.c_qkv.weight" not in sd:
        raise ConvertError("%s: no backbone.resblocks.0.attn.c_qkv.weight: not a Point-E transformer" % where)
    w = dim(sd, "ln_pre.weight", 0, where, "Point-E")
    layers = count_blocks(sd, "backbone.resblocks")
    in_ch = dim(sd, "input_proj.weight", 1, where, "Point-E")
    out_ch = dim(sd, "output_proj.weight", 0, where, "Point-E")
    heads = resolve_heads(args.heads, w, where)
    if "channel_scales" in sd or "cond_point_proj.weight" in sd:
        grid_dim = dim(sd, "clip_embed.0.weight", 0, where, "Point-E upsample")
        tensors, extras = check_expected(sd, upsampler_expected(w, layers, grid_dim, in_ch, out_ch),
                                         where, "Point-E upsample")
        config = OrderedDict([("width", w), ("layers", layers), ("heads", heads),
                              ("n_points", args.n_points or 3072), ("cond_points", args.cond_points or 1024),
                              ("grid_tokens", 256), ("grid_dim", grid_dim), ("in_channels", in_ch),
                              ("out_channels", out_ch), ("model", "upsample"), ("source", os.path.basename(where))])
        kind, name = "upsampler", "upsampler.safetensors"
        scales, biases = sd["channel_scales"], sd["channel_biases"]
        ref_s = np.array([2, 2, 2, 0.007843137255, 0.007843137255, 0.007843137255], np.float32)
        ref_b = np.array([0, 0, 0, -1, -1, -1], np.float32)
        if in_ch == 6 and not (np.allclose(scales, ref_s, rtol=1e-6) and np.allclose(biases, ref_b)):
            log("note: channel_scales/channel_biases differ from the upstream config values; the file's are kept")
    elif "clip_embed.weight" in sd and np.ndim(sd["clip_embed.weight"]) == 2:
        clip_dim = dim(sd, "clip_embed.weight", 1, where, "Point-E")
        tensors, extras = check_expected(sd, pointe_base_expected(w, layers, clip_dim, in_ch, out_ch),
                                         where, "Point-E base40M-textvec")
        n_points = args.n_points or 1024
        # base40M-imagevec has exactly the same names and shapes; only the caller knows which it is.
        config = OrderedDict([("width", w), ("layers", layers), ("heads", heads), ("n_points", n_points),
                              ("clip_dim", clip_dim), ("in_channels", in_ch), ("out_channels", out_ch),
                              ("model", args.model or "base40M-textvec"), ("source", os.path.basename(where))])
        kind, name = "pointe-base", "pointe-%s.safetensors" % (args.model or "base40M-textvec").lower()
    elif "clip_embed.0.weight" in sd:
        raise ConvertError("%s: an image-grid Point-E base model (base40M/300M/1B); blendedpc uses only "
                           "base40M-textvec and upsample" % where)
    else:
        raise ConvertError("%s: a Point-E model without CLIP conditioning (base40M-uncond?); not supported" % where)
    if extras:
        log("extra tensors not converted (%d): %s" % (len(extras), ", ".join(extras[:12])))
    return kind, config, tensors, name


# ---------------------------------------------------------------------------------------------
# Point-E SDF model (point_e/models/sdf.py CrossAttentionPointCloudSDFModel, config "sdf";
# the decoder is point_e/models/perceiver.py SimplePerceiver)

def sdf_encoder_block(p, w):
    return [(p + ".attn.c_qkv.weight", (3 * w, w)), (p + ".attn.c_qkv.bias", (3 * w,)),
            (p + ".attn.c_proj.weight", (w, w)), (p + ".attn.c_proj.bias", (w,)),
            (p + ".ln_1.weight", (w,)), (p + ".ln_1.bias", (w,)),
            (p + ".mlp.c_fc.weight", (4 * w, w)), (p + ".mlp.c_fc.bias", (4 * w,)),
            (p + ".mlp.c_proj.weight", (w, 4 * w)), (p + ".mlp.c_proj.bias", (w,)),
            (p + ".ln_2.weight", (w,)), (p + ".ln_2.bias", (w,))]


def sdf_decoder_block(p, w):
    return [(p + ".attn.c_q.weight", (w, w)), (p + ".attn.c_q.bias", (w,)),
            (p + ".attn.c_kv.weight", (2 * w, w)), (p + ".attn.c_kv.bias", (2 * w,)),
            (p + ".attn.c_proj.weight", (w, w)), (p + ".attn.c_proj.bias", (w,)),
            (p + ".ln_1.weight", (w,)), (p + ".ln_1.bias", (w,)),
            (p + ".ln_2.weight", (w,)), (p + ".ln_2.bias", (w,)),
            (p + ".mlp.c_fc.weight", (4 * w, w)), (p + ".mlp.c_fc.bias", (4 * w,)),
            (p + ".mlp.c_proj.weight", (w, 4 * w)), (p + ".mlp.c_proj.bias", (w,)),
            (p + ".ln_3.weight", (w,)), (p + ".ln_3.bias", (w,))]


def sdf_expected(w, enc_layers, dec_layers):
    e = [("encoder_input_proj.weight", (w, 3)), ("encoder_input_proj.bias", (w,))]
    for i in range(enc_layers):
        e += sdf_encoder_block("encoder.resblocks.%d" % i, w)
    e += [("decoder_input_proj.weight", (w, 3)), ("decoder_input_proj.bias", (w,))]
    for i in range(dec_layers):
        e += sdf_decoder_block("decoder.resblocks.%d" % i, w)
    e += [("ln_post.weight", (w,)), ("ln_post.bias", (w,)),
          ("output_proj.weight", (1, w)), ("output_proj.bias", (1,))]
    return OrderedDict(e)


# point_e/models/configs.py MODEL_CONFIGS["sdf"]
SDF_CONFIG = {"width": 256, "encoder_layers": 8, "encoder_heads": 4, "decoder_layers": 4, "decoder_heads": 4,
              "n_ctx": 4096}


def cmd_pointe_sdf(args):
    where = args.pt
    obj = torch_load(args.pt)
    if not looks_like_state_dict(obj):
        raise ConvertError("%s: expected a Point-E sdf state dict ({name: tensor}), found a %s"
                           % (where, type(obj).__name__))
    sd = to_numpy_state(obj, where)
    if "encoder_input_proj.weight" not in sd or "decoder.resblocks.0.attn.c_q.weight" not in sd:
        if "backbone.resblocks.0.attn.c_qkv.weight" in sd:
            raise ConvertError("%s: a Point-E diffusion model, not the sdf model; use 'convert.py pointe'" % where)
        raise ConvertError("%s: no encoder_input_proj.weight / decoder.resblocks.0.attn.c_q.weight: "
                           "not a Point-E CrossAttentionPointCloudSDFModel" % where)
    w = dim(sd, "encoder_input_proj.weight", 0, where, "Point-E sdf")
    enc_layers = count_blocks(sd, "encoder.resblocks")
    dec_layers = count_blocks(sd, "decoder.resblocks")
    tensors, extras = check_expected(sd, sdf_expected(w, enc_layers, dec_layers), where, "Point-E sdf")
    # The state dict does not record heads: the upstream config's for its width, else head dim 64.
    real = w == SDF_CONFIG["width"]
    enc_heads = resolve_heads(args.encoder_heads or (SDF_CONFIG["encoder_heads"] if real else 0), w, where)
    dec_heads = resolve_heads(args.decoder_heads or (SDF_CONFIG["decoder_heads"] if real else 0), w, where)
    config = OrderedDict([("width", w), ("encoder_layers", enc_layers), ("encoder_heads", enc_heads),
                          ("decoder_layers", dec_layers), ("decoder_heads", dec_heads),
                          ("n_ctx", args.n_ctx or SDF_CONFIG["n_ctx"]), ("model", "sdf"),
                          ("source", os.path.basename(where))])
    if extras:
        log("extra tensors not converted (%d): %s" % (len(extras), ", ".join(extras[:12])))
    return "pointe-sdf", config, tensors, "sdf.safetensors"


# ---------------------------------------------------------------------------------------------
# CLIP (openai/CLIP clip/model.py names; HF transformers names mapped to them)
# CLIP (openai/CLIP clip/model.py names; HF transformers names mapped to them)

CLIP_MERGES = 49152 - 256 - 2  # merges used by clip/simple_tokenizer.py: lines 1..48894


def hf_to_openai_names(hf, where):
    """HF CLIPModel state dict -> OpenAI names. The documented table:

      text_model.embeddings.token_embedding.weight     -> token_embedding.weight
      text_model.embeddings.position_embedding.weight  -> positional_embedding
      text_model.encoder.layers.i.self_attn.{q,k,v}_proj.{weight,bias}
                                                       -> transformer.resblocks.i.attn.in_proj_{weight,bias}
                                                          (rows q | k | v, concatenated)
      ...self_attn.out_proj.*                          -> ...attn.out_proj.*
      ...layer_norm1.* / layer_norm2.*                 -> ...ln_1.* / ...ln_2.*
      ...mlp.fc1.* / mlp.fc2.*                         -> ...mlp.c_fc.* / mlp.c_proj.*
      text_model.final_layer_norm.*                    -> ln_final.*
      text_projection.weight [E, W]                    -> text_projection [W, E] (transposed)
      vision_model.embeddings.class_embedding          -> visual.class_embedding
      vision_model.embeddings.patch_embedding.weight   -> visual.conv1.weight
      vision_model.embeddings.position_embedding.weight-> visual.positional_embedding
      vision_model.pre_layrnorm.* (sic)                -> visual.ln_pre.*
      vision_model.encoder.layers.i.*                  -> visual.transformer.resblocks.i.* (as text)
      vision_model.post_layernorm.*                    -> visual.ln_post.*
      visual_projection.weight [E, W]                  -> visual.proj [W, E] (transposed)
      logit_scale                                      -> logit_scale
      *.embeddings.position_ids                        -> dropped (a buffer of 0..n-1)
    """
    out = OrderedDict()
    used = set()

    def take(src, dst, transform=None):
        if src in hf:
            v = hf[src]
            out[dst] = transform(v) if transform else v
            used.add(src)

    for side, tower, prefix in (("text_model", "text", ""), ("vision_model", "vision", "visual.")):
        if side == "text_model":
            take("text_model.embeddings.token_embedding.weight", "token_embedding.weight")
            take("text_model.embeddings.position_embedding.weight", "positional_embedding")
        else:
            take("vision_model.embeddings.class_embedding", "visual.class_embedding")
            take("vision_model.embeddings.position_embedding.weight", "visual.positional_embedding")
            take("vision_model.embeddings.patch_embedding.weight", "visual.conv1.weight")
            take("vision_model.pre_layrnorm.weight", "visual.ln_pre.weight")
            take("vision_model.pre_layrnorm.bias", "visual.ln_pre.bias")
        n = count_blocks(hf, side + ".encoder.layers")
        for i in range(n):
            s = "%s.encoder.layers.%d." % (side, i)
            d = "%stransformer.resblocks.%d." % (prefix, i)
            for kind in ("weight", "bias"):
                parts = [s + "self_attn.%s_proj.%s" % (p, kind) for p in ("q", "k", "v")]
                missing = [p for p in parts if p not in hf]
                if missing:
                    raise ConvertError("%s: missing tensor %s" % (where, missing[0]))
                out[d + "attn.in_proj_" + kind] = np.concatenate([hf[p] for p in parts], axis=0)
                used.update(parts)
            take(s + "self_attn.out_proj.weight", d + "attn.out_proj.weight")
            take(s + "self_attn.out_proj.bias", d + "attn.out_proj.bias")
            for a, b in (("layer_norm1", "ln_1"), ("layer_norm2", "ln_2")):
                take(s + a + ".weight", d + b + ".weight")
                take(s + a + ".bias", d + b + ".bias")
            for a, b in (("fc1", "c_fc"), ("fc2", "c_proj")):
                take(s + "mlp." + a + ".weight", d + "mlp." + b + ".weight")
                take(s + "mlp." + a + ".bias", d + "mlp." + b + ".bias")
        if side == "text_model":
            take("text_model.final_layer_norm.weight", "ln_final.weight")
            take("text_model.final_layer_norm.bias", "ln_final.bias")
            take("text_projection.weight", "text_projection", lambda v: np.ascontiguousarray(v.T))
        else:
            take("vision_model.post_layernorm.weight", "visual.ln_post.weight")
            take("vision_model.post_layernorm.bias", "visual.ln_post.bias")
            take("visual_projection.weight", "visual.proj", lambda v: np.ascontiguousarray(v.T))
    take("logit_scale", "logit_scale")
    extras = [k for k in hf if k not in used and not k.endswith("position_ids")]
    return out, extras


def clip_text_expected(sd, where):
    w = dim(sd, "token_embedding.weight", 1, where, "CLIP text")
    vocab = dim(sd, "token_embedding.weight", 0, where, "CLIP text")
    ctx = dim(sd, "positional_embedding", 0, where, "CLIP text")
    e_dim = dim(sd, "text_projection", 1, where, "CLIP text")
    layers = count_blocks(sd, "transformer.resblocks")
    e = [("token_embedding.weight", (vocab, w)), ("positional_embedding", (ctx, w))]
    for i in range(layers):
        e += clip_block("transformer.resblocks.%d" % i, w)
    e += [("ln_final.weight", (w,)), ("ln_final.bias", (w,)), ("text_projection", (w, e_dim))]
    cfg = OrderedDict([("width", w), ("layers", layers), ("vocab", vocab), ("context", ctx), ("embed_dim", e_dim)])
    return OrderedDict(e), cfg


def clip_block(p, w):
    return [(p + ".attn.in_proj_weight", (3 * w, w)), (p + ".attn.in_proj_bias", (3 * w,)),
            (p + ".attn.out_proj.weight", (w, w)), (p + ".attn.out_proj.bias", (w,)),
            (p + ".ln_1.weight", (w,)), (p + ".ln_1.bias", (w,)),
            (p + ".mlp.c_fc.weight", (4 * w, w)), (p + ".mlp.c_fc.bias", (4 * w,)),
            (p + ".mlp.c_proj.weight", (w, 4 * w)), (p + ".mlp.c_proj.bias", (w,)),
            (p + ".ln_2.weight", (w,)), (p + ".ln_2.bias", (w,))]


def clip_vision_expected(sd, where):
    cw = "visual.conv1.weight"
    w = dim(sd, cw, 0, where, "CLIP vision")
    patch = dim(sd, cw, 2, where, "CLIP vision")
    tokens = dim(sd, "visual.positional_embedding", 0, where, "CLIP vision")
    e_dim = dim(sd, "visual.proj", 1, where, "CLIP vision")
    layers = count_blocks(sd, "visual.transformer.resblocks")
    grid = int(round((tokens - 1) ** 0.5))
    if grid * grid + 1 != tokens:
        raise ConvertError("%s: visual.positional_embedding has %d rows, not a square grid + 1" % (where, tokens))
    e = [("visual.class_embedding", (w,)), ("visual.positional_embedding", (tokens, w)),
         ("visual.proj", (w, e_dim)), ("visual.conv1.weight", (w, 3, patch, patch)),
         ("visual.ln_pre.weight", (w,)), ("visual.ln_pre.bias", (w,))]
    for i in range(layers):
        e += clip_block("visual.transformer.resblocks.%d" % i, w)
    e += [("visual.ln_post.weight", (w,)), ("visual.ln_post.bias", (w,))]
    cfg = OrderedDict([("vision_width", w), ("vision_layers", layers), ("patch", patch),
                       ("image_size", grid * patch), ("vision_embed_dim", e_dim)])
    return OrderedDict(e), cfg


def clip_arch(vcfg, tcfg):
    if vcfg:
        known = {(768, 32): "vit-b32", (768, 16): "vit-b16", (1024, 14): "vit-l14"}
        return known.get((vcfg["vision_width"], vcfg["patch"]),
                         "vit-w%d-p%d" % (vcfg["vision_width"], vcfg["patch"]))
    known = {768: "vit-l14", 512: "vit-b32"}
    return known.get(tcfg["width"], "w%d" % tcfg["width"])


def bytes_to_unicode_table():
    """CLIP's byte -> unicode map, in the order that defines ids 0..255 (clip/simple_tokenizer.py bytes_to_unicode)."""
    bs = list(range(ord("!"), ord("~") + 1)) + list(range(0xA1, 0xAC + 1)) + list(range(0xAE, 0xFF + 1))
    cs = bs[:]
    n = 0
    for b in range(256):
        if b not in bs:
            bs.append(b)
            cs.append(256 + n)
            n += 1
    return [chr(c) for c in cs]


def clip_vocab(merges):
    v = bytes_to_unicode_table()
    v = v + [c + "</w>" for c in v]
    v += ["".join(m.split(" ")) for m in merges]
    return v + ["<|startoftext|>", "<|endoftext|>"]


def read_merges(path, n_merges, vocab_json=None):
    """The merges as a list of 'a b' lines (header dropped), the first n_merges of them."""
    if path.endswith(".gz"):
        with gzip.open(path, "rb") as f:
            text = f.read().decode("utf-8")
    else:
        with open(path, "rb") as f:
            text = f.read().decode("utf-8")
    lines = text.split("\n")
    # The header: '"bpe_simple_vocab_16e6.txt#version: 0.2' in CLIP's .gz, '#version: 0.2' in HF's merges.txt.
    if lines and "#version" in lines[0]:
        lines = lines[1:]
    merges = []
    for ln in lines:
        if len(merges) == n_merges:
            break
        if ln == "":
            continue
        if len(ln.split(" ")) != 2:
            raise ConvertError("%s: '%s' is not a merge 'A B'" % (path, ln[:60]))
        merges.append(ln)
    if len(merges) < n_merges:
        raise ConvertError("%s: %d merges, the token table needs %d" % (path, len(merges), n_merges))
    if vocab_json:
        with open(vocab_json, encoding="utf-8") as f:
            vocab = json.load(f)
        ours = clip_vocab(merges)
        bad = [(i, t) for i, t in enumerate(ours) if vocab.get(t) != i]
        if bad:
            i, t = bad[0]
            raise ConvertError("%s: token %r has id %s, but merges.txt implies %d (%d mismatches)"
                               % (vocab_json, t, vocab.get(t), i, len(bad)))
        if len(vocab) != len(ours):
            raise ConvertError("%s: %d entries, merges.txt implies %d" % (vocab_json, len(vocab), len(ours)))
    return merges


def load_clip_source(src, where):
    """(OpenAI-named numpy state dict, source description, hf config or None)."""
    if os.path.isdir(src):
        hf_cfg = None
        if os.path.exists(os.path.join(src, "config.json")):
            with open(os.path.join(src, "config.json"), encoding="utf-8") as f:
                hf_cfg = json.load(f)
        st = os.path.join(src, "model.safetensors")
        bin_ = os.path.join(src, "pytorch_model.bin")
        if os.path.exists(st):
            hf, _ = read_safetensors(st)
            hf = OrderedDict((k, v.astype(np.float32) if v.dtype.kind == "f" else v) for k, v in hf.items())
        elif os.path.exists(bin_):
            obj = torch_load(bin_)
            if not looks_like_state_dict(obj):
                raise ConvertError("%s: not a state dict" % bin_)
            hf = to_numpy_state(obj, bin_)
        else:
            raise ConvertError("%s: a folder without model.safetensors or pytorch_model.bin: not a Hugging Face "
                               "CLIP folder" % src)
        if not any(k.startswith(("text_model.", "vision_model.")) for k in hf):
            raise ConvertError("%s: no text_model.* / vision_model.* tensors: not a Hugging Face CLIPModel" % src)
        sd, extras = hf_to_openai_names(hf, src)
        if extras:
            log("extra tensors not converted (%d): %s" % (len(extras), ", ".join(extras[:12])))
        return sd, "hf", hf_cfg
    if not os.path.exists(src):
        raise ConvertError("%s: no such file or folder" % src)
    if is_torchscript_archive(src):
        torch = _torch()
        try:
            m = torch.jit.load(src, map_location="cpu")
        except RuntimeError as e:
            raise ConvertError("%s: torch.jit.load failed (%s)" % (src, str(e).splitlines()[0]))
        sd = to_numpy_state(m.state_dict(), src)
        kind = "openai-torchscript"
    else:
        obj = torch_load(src)
        if isinstance(obj, dict) and "state_dict" in obj and isinstance(obj["state_dict"], dict):
            obj = obj["state_dict"]
        if not looks_like_state_dict(obj):
            m = module_state_dict(obj)
            if m is None:
                raise ConvertError("%s: neither a TorchScript archive nor a CLIP state dict" % src)
            obj = m
        sd = to_numpy_state(obj, src)
        kind = "openai-state-dict"
    return sd, kind, None


def hf_check_activation(hf_cfg, towers, where):
    if not hf_cfg:
        return
    for t in towers:
        c = hf_cfg.get("%s_config" % t) or {}
        act = c.get("hidden_act", "quick_gelu")
        if act != "quick_gelu":
            raise ConvertError("%s: %s_config.hidden_act is '%s'; blendedpc's CLIP uses QuickGELU (OpenAI CLIP)"
                               % (where, t, act))


def cmd_clip(args):
    where = args.src
    sd, source_kind, hf_cfg = load_clip_source(args.src, where)
    has_text = "token_embedding.weight" in sd
    has_vision = "visual.conv1.weight" in sd
    if not has_text and not has_vision:
        if "backbone.resblocks.0.attn.c_qkv.weight" in sd:
            raise ConvertError("%s: this is a Point-E checkpoint; use 'convert.py pointe'" % where)
        raise ConvertError("%s: neither token_embedding.weight nor visual.conv1.weight: not a CLIP checkpoint" % where)
    want_text = args.tower in ("text", "both")
    want_vision = args.tower in ("vision", "both")
    if want_text and not has_text:
        raise ConvertError("%s: --tower %s but the checkpoint has no text tower" % (where, args.tower))
    if want_vision and not has_vision:
        raise ConvertError("%s: --tower %s but the checkpoint has no vision tower" % (where, args.tower))
    hf_check_activation(hf_cfg, [t for t, on in (("text", want_text), ("vision", want_vision)) if on], where)
    tensors = OrderedDict()
    config = OrderedDict()
    tcfg = vcfg = None
    dropped = [k for k in ("input_resolution", "context_length", "vocab_size") if k in sd]
    if has_text:
        exp_t, tcfg = clip_text_expected(sd, where)
    if has_vision:
        exp_v, vcfg = clip_vision_expected(sd, where)
    if want_text:
        t, _ = check_expected(sd, exp_t, where, "CLIP text")
        tensors.update(t)
        hf_heads = (hf_cfg or {}).get("text_config", {}).get("num_attention_heads") if hf_cfg else None
        config.update(tcfg)
        # openai/CLIP build_model: transformer_heads = transformer_width // 64
        config["text_heads"] = args.heads or hf_heads or tcfg["width"] // 64
    if want_vision:
        v, _ = check_expected(sd, exp_v, where, "CLIP vision")
        tensors.update(v)
        hf_heads = (hf_cfg or {}).get("vision_config", {}).get("num_attention_heads") if hf_cfg else None
        config.update(vcfg)
        # openai/CLIP build_model: vision_heads = vision_width // 64
        config["vision_heads"] = args.vision_heads or hf_heads or vcfg["vision_width"] // 64
    # The C++ encoders (model/clip_text.cpp, model/clip_vision.cpp) read one config "heads",
    # falling back to width / 64 (build_model's rule) when it is absent.
    if want_text and not want_vision:
        config["heads"] = config["text_heads"]
    elif want_vision and not want_text:
        config.update([("width", vcfg["vision_width"]), ("layers", vcfg["vision_layers"]),
                       ("heads", config["vision_heads"]), ("patch", vcfg["patch"]),
                       ("resolution", vcfg["image_size"]), ("embed_dim", vcfg["vision_embed_dim"])])
    else:
        th, vh = config["text_heads"], config["vision_heads"]
        if th == vh:
            config["heads"] = th
        elif th != tcfg["width"] // 64 or vh != vcfg["vision_width"] // 64:
            raise ConvertError("the towers have different head counts (text %d, vision %d) that are not width/64: "
                               "a combined file cannot record both; convert with --tower text and --tower vision "
                               "into two files" % (th, vh))
        # else: no "heads": each tower uses its width / 64, exactly the OpenAI models' heads.
    if "logit_scale" in sd:
        tensors["logit_scale"] = np.asarray(sd["logit_scale"], np.float32).reshape(())
    for k in dropped:
        config[k] = int(np.asarray(sd[k]).reshape(-1)[0])
    known = set(exp_t if has_text else ()) | set(exp_v if has_vision else ()) | {"logit_scale"} | set(dropped)
    extras = [k for k in sd if k not in known]
    if extras:
        log("extra tensors not converted (%d): %s" % (len(extras), ", ".join(extras[:12])))
    skipped = [n for n, on, has in (("text", want_text, has_text), ("vision", want_vision, has_vision))
               if has and not on]
    if skipped:
        log("tower(s) not converted (see --tower): %s" % ", ".join(skipped))
    arch = clip_arch(vcfg, tcfg)
    config["arch"] = arch
    config["source"] = os.path.basename(os.path.normpath(where))
    config["source_format"] = source_kind
    if want_text:
        n_merges = tcfg["vocab"] - 512 - 2
        merges_path = args.merges
        vocab_json = None
        if not merges_path and os.path.isdir(args.src):
            if os.path.exists(os.path.join(args.src, "merges.txt")):
                merges_path = os.path.join(args.src, "merges.txt")
                if os.path.exists(os.path.join(args.src, "vocab.json")):
                    vocab_json = os.path.join(args.src, "vocab.json")
        if not merges_path:
            cand = os.path.join(os.path.dirname(os.path.abspath(args.src)), "bpe_simple_vocab_16e6.txt.gz")
            if os.path.exists(cand):
                merges_path = cand
        if not merges_path:
            raise ConvertError("the text tower needs the tokenizer merges: pass --merges "
                               "bpe_simple_vocab_16e6.txt.gz (shipped in the 'clip' package, clip/) or a Hugging "
                               "Face merges.txt")
        if args.merges and args.merges.endswith("merges.txt"):
            vj = os.path.join(os.path.dirname(os.path.abspath(args.merges)), "vocab.json")
            vocab_json = vj if os.path.exists(vj) else None
        merges = read_merges(merges_path, n_merges, vocab_json)
        text = ("\n".join(merges) + "\n").encode("utf-8")
        # Last, so that every float tensor before it stays 4-byte aligned in the mapping.
        tensors["bpe_merges"] = np.frombuffer(text, dtype=np.uint8).copy()
        config["merges"] = n_merges
        log("tokenizer: %d merges from %s%s" % (n_merges, merges_path, " (checked against vocab.json)" if vocab_json else ""))
    kind = {"text": "clip-text", "vision": "clip-vision", "both": "clip"}[args.tower]
    suffix = {"text": "-text", "vision": "-vision", "both": ""}[args.tower]
    return kind, config, tensors, "clip-%s%s.safetensors" % (arch, suffix)


# ---------------------------------------------------------------------------------------------
# PointNet part segmentation from ailia's ONNX export (fxia22 PointNetDenseCls, ailia-models point_segmentation/pointnet_pytorch)

# fxia22 misc/num_seg_classes.txt
FXIA22_PARTS = {"airplane": 4, "bag": 2, "cap": 2, "car": 4, "chair": 4, "earphone": 3, "guitar": 3, "knife": 2,
                "lamp": 4, "laptop": 2, "motorbike": 6, "mug": 2, "pistol": 3, "rocket": 3, "skateboard": 3,
                "table": 3}

# The layers of PointNetDenseCls(k, feature_transform=False) in execution order:
# (name, type, in, out); 'bn' rows follow the layer they normalise.
def fxia22_layers(k):
    return [("feat.stn.conv1", "conv", 3, 64), ("feat.stn.bn1", "bn", 64, 64),
            ("feat.stn.conv2", "conv", 64, 128), ("feat.stn.bn2", "bn", 128, 128),
            ("feat.stn.conv3", "conv", 128, 1024), ("feat.stn.bn3", "bn", 1024, 1024),
            ("feat.stn.fc1", "fc", 1024, 512), ("feat.stn.bn4", "bn", 512, 512),
            ("feat.stn.fc2", "fc", 512, 256), ("feat.stn.bn5", "bn", 256, 256),
            ("feat.stn.fc3", "fc", 256, 9),
            ("feat.conv1", "conv", 3, 64), ("feat.bn1", "bn", 64, 64),
            ("feat.conv2", "conv", 64, 128), ("feat.bn2", "bn", 128, 128),
            ("feat.conv3", "conv", 128, 1024), ("feat.bn3", "bn", 1024, 1024),
            ("conv1", "conv", 1088, 512), ("bn1", "bn", 512, 512),
            ("conv2", "conv", 512, 256), ("bn2", "bn", 256, 256),
            ("conv3", "conv", 256, 128), ("bn3", "bn", 128, 128),
            ("conv4", "conv", 128, k)]


def onnx_param_ops(path):
    """The graph's parametric ops in graph (= execution) order, each as a dict:
    {'op': 'conv'|'fc'|'bn', 'w','b' or BN 'scale','bias','mean','var','eps', 'names'}."""
    try:
        import onnx
        from onnx import numpy_helper
    except ImportError:
        raise ConvertError("the onnx package is needed: run scripts/setup.sh (Debian python3-onnx)")
    try:
        model = onnx.load(path)
    except Exception as e:  # onnx raises DecodeError and others
        raise ConvertError("%s: not an ONNX model (%s)" % (path, e))
    g = model.graph
    inits = {t.name: numpy_helper.to_array(t) for t in g.initializer}
    consts = {}
    for n in g.node:
        if n.op_type == "Constant" and n.attribute:
            for a in n.attribute:
                if a.name == "value":
                    consts[n.output[0]] = numpy_helper.to_array(a.t)
    producers = {o: n for n in g.node for o in n.output}

    def value(name):
        if name in inits:
            return inits[name]
        if name in consts:
            return consts[name]
        # Constant-folding may leave a Transpose/Identity of an initializer (MatMul weights).
        n = producers.get(name)
        if n is not None and n.op_type in ("Identity", "Transpose") and n.input[0] in inits:
            v = inits[n.input[0]]
            if n.op_type == "Transpose":
                perm = [a.ints for a in n.attribute if a.name == "perm"]
                v = np.transpose(v, perm[0] if perm else None)
            return v
        return None

    def attr(n, key, default):
        for a in n.attribute:
            if a.name == key:
                return onnx.helper.get_attribute_value(a)
        return default

    ops = []
    consumed_adds = set()
    nodes = list(g.node)
    for idx, n in enumerate(nodes):
        if n.op_type == "Conv":
            w = value(n.input[1])
            if w is None:
                raise ConvertError("%s: Conv node '%s' has no constant weight" % (path, n.name))
            b = value(n.input[2]) if len(n.input) > 2 and n.input[2] else np.zeros(w.shape[0], np.float32)
            ops.append({"op": "conv", "w": w.astype(np.float32), "b": b.astype(np.float32), "names": list(n.input[1:])})
        elif n.op_type == "Gemm":
            w = value(n.input[1])
            if w is None:
                continue
            if attr(n, "transB", 0) == 0:
                w = w.T
            alpha, beta = attr(n, "alpha", 1.0), attr(n, "beta", 1.0)
            b = value(n.input[2]) if len(n.input) > 2 and n.input[2] else np.zeros(w.shape[0], np.float32)
            ops.append({"op": "fc", "w": (alpha * w).astype(np.float32), "b": (beta * b).astype(np.float32),
                        "names": list(n.input[1:])})
        elif n.op_type == "MatMul":
            w = value(n.input[1])
            if w is None or w.ndim != 2:
                continue  # the x . trans product: both operands are activations
            b = np.zeros(w.shape[1], np.float32)
            names = [n.input[1]]
            for m in nodes[idx + 1:]:
                if m.op_type == "Add" and n.output[0] in m.input:
                    other = m.input[1] if m.input[0] == n.output[0] else m.input[0]
                    bv = value(other)
                    if bv is not None and bv.shape == (w.shape[1],):
                        b = bv
                        names.append(other)
                        consumed_adds.add(m.name or id(m))
                    break
            ops.append({"op": "fc", "w": np.ascontiguousarray(w.T).astype(np.float32), "b": b.astype(np.float32),
                        "names": names})
        elif n.op_type == "BatchNormalization":
            vals = [value(x) for x in n.input[1:5]]
            if any(v is None for v in vals):
                raise ConvertError("%s: BatchNormalization '%s' without constant statistics" % (path, n.name))
            ops.append({"op": "bn", "scale": vals[0], "bias": vals[1], "mean": vals[2], "var": vals[3],
                        "eps": float(attr(n, "epsilon", 1e-5)), "names": list(n.input[1:5])})
    inputs = [i for i in g.input if i.name not in inits]
    outputs = list(g.output)
    return ops, inputs, outputs


def cmd_pointnet_onnx(args):
    where = args.onnx
    ops, inputs, outputs = onnx_param_ops(args.onnx)
    in_names = [i.name for i in inputs]
    out_names = [o.name for o in outputs]
    convs = [o for o in ops if o["op"] == "conv"]
    if in_names == ["points"] or (len(out_names) >= 1 and not any(o["op"] == "conv" and o["w"].shape[1] == 1088
                                                                  for o in convs)):
        raise ConvertError("%s: no 1088-channel head conv (inputs %s, outputs %s): not a PointNet part "
                           "segmenter (ailia's cls_model_100.onnx is the classifier)" % (where, in_names, out_names))
    if not convs or convs[-1]["w"].shape[1] != 128:
        raise ConvertError("%s: the last conv does not take 128 channels: not fxia22's PointNetDenseCls" % where)
    k = int(convs[-1]["w"].shape[0])
    if args.category in FXIA22_PARTS and FXIA22_PARTS[args.category] != k:
        raise ConvertError("%s: the network has %d part labels but a %s has %d (fxia22 num_seg_classes.txt): "
                           "wrong file for --category %s?" % (where, k, args.category, FXIA22_PARTS[args.category],
                                                             args.category))
    if any(o["op"] == "conv" and o["w"].shape[1:] == (64, 1) and o["w"].shape[0] == 4096 for o in ops):
        raise ConvertError("%s: has a feature transform (STNkd 64): feature_transform=True is not supported" % where)
    layers = fxia22_layers(k)
    tensors = OrderedDict()
    folded = []
    i = 0
    li = 0
    while li < len(layers):
        name, typ, cin, cout = layers[li]
        if i >= len(ops):
            raise ConvertError("%s: the graph ends before layer %s" % (where, name))
        op = ops[i]
        if typ in ("conv", "fc"):
            if op["op"] != typ and not (typ == "fc" and op["op"] == "conv"):
                raise ConvertError("%s: expected %s (%s) at parametric op %d, found %s" % (where, name, typ, i, op["op"]))
            w = op["w"]
            w2 = w.reshape(w.shape[0], -1)
            if w2.shape != (cout, cin):
                raise ConvertError("%s: %s has weight %s, expected [%d, %d]" % (where, name, list(w.shape), cout, cin))
            tensors[name + ".weight"] = w2.reshape(cout, cin, 1) if typ == "conv" else w2
            tensors[name + ".bias"] = op["b"].reshape(cout)
            i += 1
            li += 1
            if li < len(layers) and layers[li][1] == "bn":
                bn_name, _, c, _ = layers[li]
                if i < len(ops) and ops[i]["op"] == "bn":
                    b = ops[i]
                    if b["scale"].shape != (c,):
                        raise ConvertError("%s: %s has %s channels, expected %d" % (where, bn_name, b["scale"].shape, c))
                    if abs(b["eps"] - 1e-5) > 1e-9:
                        # Fold a non-default epsilon into running_var so the loader's eps 1e-5 gives the same.
                        var = (b["var"].astype(np.float64) + b["eps"] - 1e-5).astype(np.float32)
                    else:
                        var = b["var"]
                    tensors[bn_name + ".weight"] = b["scale"].astype(np.float32)
                    tensors[bn_name + ".bias"] = b["bias"].astype(np.float32)
                    tensors[bn_name + ".running_mean"] = b["mean"].astype(np.float32)
                    tensors[bn_name + ".running_var"] = var.astype(np.float32)
                    i += 1
                else:
                    # The exporter folded this BatchNorm into the preceding conv (torch.onnx eval-mode
                    # Conv+BN fusion): the weights above already include it. Write the identity BN:
                    # (v - 0) / sqrt(var + 1e-5) * 1 + 0 with var = 1 - 1e-5 (nearest float32), so the
                    # loader's eval BN reproduces the folded affine to float32 rounding.
                    folded.append(bn_name)
                    tensors[bn_name + ".weight"] = np.ones(c, np.float32)
                    tensors[bn_name + ".bias"] = np.zeros(c, np.float32)
                    tensors[bn_name + ".running_mean"] = np.zeros(c, np.float32)
                    tensors[bn_name + ".running_var"] = np.full(c, 1.0 - 1e-5, np.float32)
                li += 1
        else:
            raise ConvertError("%s: unexpected BatchNorm at parametric op %d" % (where, i))
    if i != len(ops):
        raise ConvertError("%s: %d parametric ops after conv4: not fxia22's PointNetDenseCls" % (where, len(ops) - i))
    # Order the tensors as the state dict does: feat.stn, feat.conv*, feat.bn*, conv1..4, bn1..3.
    order = []
    for p in ("feat.stn.", "feat.", ""):
        for kind in (["conv1", "conv2", "conv3", "fc1", "fc2", "fc3", "bn1", "bn2", "bn3", "bn4", "bn5"] if p == "feat.stn."
                     else ["conv1", "conv2", "conv3", "bn1", "bn2", "bn3"] if p == "feat."
                     else ["conv1", "conv2", "conv3", "conv4", "bn1", "bn2", "bn3"]):
            for s in ("weight", "bias", "running_mean", "running_var"):
                if p + kind + "." + s in tensors:
                    order.append(p + kind + "." + s)
    tensors = OrderedDict((n, tensors[n]) for n in order)
    if folded:
        log("BatchNorm folded into the convs by the exporter (%d): %s; written as identity BatchNorm"
            % (len(folded), ", ".join(folded)))
    else:
        log("BatchNorm kept as separate nodes: statistics copied")
    config = OrderedDict([("k", k), ("category", args.category), ("bn_folded", folded),
                          ("source", os.path.basename(where))])
    if in_names and in_names != ["point"]:
        log("note: ONNX input is named %s (ailia's is 'point')" % in_names)
    return "pointnet-seg", config, tensors, "pointnet-seg-%s.safetensors" % args.category


# ---------------------------------------------------------------------------------------------
# ShapeTalk PointNet classifier (changeit3d models/pointcloud_classifier.py PointcloudClassifier)

SHAPETALK_CLASSES = ["airplane", "bag", "bathtub", "bed", "bench", "bookshelf", "bottle", "bowl", "cabinet", "cap",
                     "chair", "clock", "display", "dresser", "faucet", "flowerpot", "guitar", "helmet", "knife",
                     "lamp", "mug", "person", "pistol", "plant", "scissors", "skateboard", "sofa", "table",
                     "trashbin", "vase"]


def pointnet_cls_expected(n_classes, dims=(64, 64, 128, 128, 1024)):
    e = []
    cin = 3
    for j, c in enumerate(dims):
        conv, bn = 3 * j, 3 * j + 1
        e += [("encoder.pre_pooling_feature.%d.weight" % conv, (c, cin, 1)),
              ("encoder.pre_pooling_feature.%d.bias" % conv, (c,))]
        e += [("encoder.pre_pooling_feature.%d.%s" % (bn, s), (c,)) for s in ("weight", "bias", "running_mean", "running_var")]
        cin = c
    e += [("decoder.0.weight", (512, dims[-1]))]
    e += [("decoder.1.%s" % s, (512,)) for s in ("weight", "bias", "running_mean", "running_var")]
    e += [("decoder.3.weight", (256, 512))]
    e += [("decoder.4.%s" % s, (256,)) for s in ("weight", "bias", "running_mean", "running_var")]
    e += [("decoder.7.weight", (n_classes, 256)), ("decoder.7.bias", (n_classes,))]
    return OrderedDict(e)


def load_class_map(path):
    try:
        with open(path, "rb") as f:
            m = pickle.load(f)
    except Exception:
        m = torch_load(path)
    if not isinstance(m, dict) or not all(isinstance(v, int) for v in m.values()):
        raise ConvertError("%s: expected a {class name: index} dict" % path)
    return m


def cmd_pointnet_cls(args):
    where = args.pt
    obj = torch_load(args.pt)
    sd = module_state_dict(obj)
    if sd is None and isinstance(obj, dict):
        for key in ("model_state_dict", "state_dict", "model"):
            if key in obj:
                inner = obj[key]
                sd = module_state_dict(inner) or (inner if isinstance(inner, dict) else None)
                break
        if sd is None and looks_like_state_dict(obj):
            sd = obj
    if sd is None:
        raise ConvertError("%s: neither a pickled classifier module nor a state dict" % where)
    sd = OrderedDict((k[len("module."):] if k.startswith("module.") else k, v) for k, v in sd.items())
    if "decoder.7.weight" not in sd or "encoder.pre_pooling_feature.0.weight" not in sd:
        if "feat.stn.conv1.weight" in sd:
            raise ConvertError("%s: this is a fxia22 PointNet part segmenter, not the ShapeTalk classifier" % where)
        raise ConvertError("%s: no encoder.pre_pooling_feature.* / decoder.7.*: not the ShapeTalk PointNet "
                           "classifier (changeit3d PointcloudClassifier)" % where)
    sd = to_numpy_state(OrderedDict((k, v) for k, v in sd.items() if not k.endswith("num_batches_tracked")), where)
    n_classes = dim(sd, "decoder.7.weight", 0, where, "ShapeTalk classifier")
    tensors, extras = check_expected(sd, pointnet_cls_expected(n_classes), where, "ShapeTalk classifier")
    if extras:
        log("extra tensors not converted (%d): %s" % (len(extras), ", ".join(extras[:12])))
    cmap_path = args.class_map
    if not cmap_path:
        cand = os.path.join(os.path.dirname(os.path.abspath(where)), "class_name_to_idx.pkl")
        cmap_path = cand if os.path.exists(cand) else None
    if cmap_path:
        cmap = load_class_map(cmap_path)
    elif n_classes == len(SHAPETALK_CLASSES):
        log("no class_name_to_idx.pkl given: using the 30 ShapeTalk classes in alphabetical order")
        cmap = {c: i for i, c in enumerate(SHAPETALK_CLASSES)}
    else:
        raise ConvertError("%s: %d classes; pass --class-map class_name_to_idx.pkl" % (where, n_classes))
    if sorted(cmap.values()) != list(range(n_classes)):
        raise ConvertError("class map: indices %s are not 0..%d" % (sorted(cmap.values())[:5], n_classes - 1))
    classes = [None] * n_classes
    for name, i in cmap.items():
        classes[i] = name
    config = OrderedDict([("n_classes", n_classes), ("class_names", classes), ("bn_eps", 1e-5),
                          ("conv_dims", [64, 64, 128, 128, 1024]), ("source", os.path.basename(where))])
    return "pointnet-cls", config, tensors, "pointnet-cls-shapetalk.safetensors"


# ---------------------------------------------------------------------------------------------
# ChangeIt3D's shape-part predictors (changeit3d models/shape_part_segmentors.py
# load_shape_net_parts_segmentor: PointNetDenseCls(k=ShapeNetParts.n_parts[class],
# feature_transform=False) of its vendored external_tools/part_segmentation_pytorch/pointnet/model.py,
# load_state_dict(torch.load("best_seg_model_<class>.pth")); all_metrics.py Test-6 loads one per class)

# in_out/datasets/shape_net_parts.py ShapeNetParts.n_parts and idx_to_segmentation_part_name
# (1-based upstream; written here in label order 0..k-1, None and unnamed slots as "").
CHANGEIT3D_PARTS = OrderedDict([
    ("airplane", ["body", "wings", "rudder", "engines"]), ("bag", ["handle", "body"]), ("cap", ["crown", "visor"]),
    ("car", ["", "", "", ""]), ("chair", ["back", "seat", "leg", "arm"]), ("earphone", ["", "", ""]),
    ("guitar", ["headstock", "neck", "body"]), ("knife", ["blade", "handle"]),
    ("lamp", ["floor-base", "shade", "canopy", "body"]), ("laptop", ["", ""]), ("motorbike", [""] * 6),
    ("mug", ["handle", "body"]), ("pistol", ["", "", ""]), ("rocket", ["", "", ""]),
    ("skateboard", ["wheels", "deck", "truck"]), ("table", ["top", "leg", ""])])


def fxia22_expected(k):
    e = OrderedDict()
    for name, typ, cin, cout in fxia22_layers(k):
        if typ == "bn":
            for s in ("weight", "bias", "running_mean", "running_var"):
                e["%s.%s" % (name, s)] = (cin,)
        else:
            e[name + ".weight"] = (cout, cin, 1) if typ == "conv" else (cout, cin)
            e[name + ".bias"] = (cout,)
    return e


def changeit3d_class_of(path):
    m = re.search(r"best_seg_model_([a-z]+)\.pth?$", os.path.basename(path))
    return m.group(1) if m else None


def cmd_changeit3d_partseg(args):
    where = args.pth
    shape_class = args.shape_class or changeit3d_class_of(where)
    if not shape_class:
        raise ConvertError("%s: give --class (the file name is not best_seg_model_<class>.pth)" % where)
    if shape_class not in CHANGEIT3D_PARTS:
        raise ConvertError("%s: '%s' is not one of ChangeIt3D's part-predictor classes (%s)"
                           % (where, shape_class, ", ".join(CHANGEIT3D_PARTS)))
    obj = torch_load(where)
    sd = module_state_dict(obj)
    if sd is None and isinstance(obj, dict):
        for key in ("model_state_dict", "state_dict", "model"):
            if key in obj and isinstance(obj[key], dict):
                sd = obj[key]
                break
        if sd is None and looks_like_state_dict(obj):
            sd = obj
    if sd is None:
        raise ConvertError("%s: not a state dict (ChangeIt3D saves PointNetDenseCls.state_dict())" % where)
    sd = OrderedDict((k[len("module."):] if k.startswith("module.") else k, v) for k, v in sd.items())
    if "feat.stn.conv1.weight" not in sd or "conv4.weight" not in sd:
        if "decoder.7.weight" in sd:
            raise ConvertError("%s: this is the ShapeTalk shape classifier (use pointnet-cls)" % where)
        raise ConvertError("%s: no feat.stn.conv1 / conv4: not a PointNetDenseCls state dict" % where)
    if any(k.startswith("feat.fstn.") for k in sd):
        raise ConvertError("%s: has a feature transform (feat.fstn): ChangeIt3D loads feature_transform=False" % where)
    sd = to_numpy_state(OrderedDict((k, v) for k, v in sd.items() if not k.endswith("num_batches_tracked")), where)
    k = dim(sd, "conv4.weight", 0, where, "PointNetDenseCls")
    parts = CHANGEIT3D_PARTS[shape_class]
    if k != len(parts):
        raise ConvertError("%s: conv4 has %d part labels but ChangeIt3D's %s predictor has %d (ShapeNetParts.n_parts)"
                           % (where, k, shape_class, len(parts)))
    tensors, extras = check_expected(sd, fxia22_expected(k), where, "PointNetDenseCls")
    if extras:
        raise ConvertError("%s: unexpected tensors for PointNetDenseCls(feature_transform=False): %s"
                           % (where, ", ".join(extras[:8])))
    # No "category" key: these are ChangeIt3D's label orders, not BlendedPC's segmenter tables.
    config = OrderedDict([("k", k), ("shape_class", shape_class), ("parts", parts),
                          ("part_order", "changeit3d idx_to_segmentation_part_name - 1"),
                          ("input", "swap axes (x, z, y), then center_in_unit_sphere"),
                          ("source", os.path.basename(where))])
    return "pointnet-seg", config, tensors, "changeit3d-partseg-%s.safetensors" % shape_class


# ---------------------------------------------------------------------------------------------

def output_path(out, default_name):
    if out is None:
        return default_name
    if os.path.isdir(out) or out.endswith(os.sep):
        return os.path.join(out, default_name)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(prog="convert.py", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)

    def common(p):
        p.add_argument("--out", help="output file, or a directory (the conventional file name is used)")
        p.add_argument("--dtype", choices=("f32", "f16", "bf16"), default="f32",
                       help="storage type of float tensors (default f32)")

    p = sub.add_parser("bpcdiff", help="BlendedPC Lightning .ckpt -> inpaint-e-<C>.safetensors")
    p.add_argument("ckpt")
    p.add_argument("--category", required=True, choices=BPCDIFF_CATEGORIES)
    p.add_argument("--keep-unused", action="store_true",
                   help="keep the unused original Point-E blocks backbone.resblocks.* (default: drop)")
    p.add_argument("--heads", type=int, default=0, help="attention heads (default width/64 = 8)")
    common(p)
    p.set_defaults(func=cmd_bpcdiff)

    p = sub.add_parser("pointe", help="Point-E upsample_40m.pt / base_40m_textvec.pt")
    p.add_argument("pt")
    p.add_argument("--heads", type=int, default=0, help="attention heads (default width/64 = 8)")
    p.add_argument("--n-points", type=int, default=0, help="points denoised (default 3072 upsampler, 1024 base)")
    p.add_argument("--cond-points", type=int, default=0, help="upsampler low-res points (default 1024)")
    p.add_argument("--model", choices=("base40M-textvec", "base40M-imagevec"), default=None,
                   help="what a plain base file is (the two have identical tensors; default base40M-textvec)")
    common(p)
    p.set_defaults(func=cmd_pointe)

    p = sub.add_parser("pointe-sdf", help="Point-E sdf.pt (point cloud -> signed distance)")
    p.add_argument("pt")
    p.add_argument("--encoder-heads", type=int, default=0, help="encoder heads (default: the sdf config's 4)")
    p.add_argument("--decoder-heads", type=int, default=0, help="decoder heads (default: the sdf config's 4)")
    p.add_argument("--n-ctx", type=int, default=0, help="cloud points the model expects (default 4096)")
    common(p)
    p.set_defaults(func=cmd_pointe_sdf)

    p = sub.add_parser("clip", help="OpenAI CLIP .pt (TorchScript) or Hugging Face CLIP folder")
    p.add_argument("src")
    p.add_argument("--tower", choices=("text", "vision", "both"), required=True)
    p.add_argument("--merges", help="bpe_simple_vocab_16e6.txt.gz or a Hugging Face merges.txt "
                                    "(default: merges.txt in a HF folder, or the .gz beside the .pt)")
    p.add_argument("--heads", type=int, default=0, help="text heads (default width/64)")
    p.add_argument("--vision-heads", type=int, default=0, help="vision heads (default width/64)")
    common(p)
    p.set_defaults(func=cmd_clip)

    p = sub.add_parser("pointnet-onnx", help="ailia's fxia22 PointNet <category>_100.onnx")
    p.add_argument("onnx")
    p.add_argument("--category", required=True)
    common(p)
    p.set_defaults(func=cmd_pointnet_onnx)

    p = sub.add_parser("pointnet-cls", help="ShapeTalk PointNet classifier (best_model.pkl)")
    p.add_argument("pt")
    p.add_argument("--class-map", help="class_name_to_idx.pkl (default: beside the model file, else the 30 "
                                       "ShapeTalk classes alphabetically)")
    common(p)
    p.set_defaults(func=cmd_pointnet_cls)

    p = sub.add_parser("changeit3d-partseg", help="ChangeIt3D's part predictor best_seg_model_<class>.pth")
    p.add_argument("pth")
    p.add_argument("--class", dest="shape_class", help="shape class (default: from the file name)")
    common(p)
    p.set_defaults(func=cmd_changeit3d_partseg)

    args = ap.parse_args(argv)
    try:
        src = getattr(args, "ckpt", None) or getattr(args, "pt", None) or getattr(args, "src", None) \
            or getattr(args, "pth", None) or args.onnx
        if not os.path.exists(src):
            raise ConvertError("%s: no such file or folder" % src)
        kind, config, tensors, default_name = args.func(args)
        path = output_path(args.out, default_name)
        config = OrderedDict(config)
        if os.path.isfile(src):
            config["source_sha256"] = sha256_file(src)  # provenance: compare with the published sums
        config["converter_version"] = CONVERTER_VERSION
        meta = OrderedDict([("format", FORMAT), ("kind", kind), ("config", json.dumps(config))])
        header, blobs = safetensors_bytes(tensors, meta, args.dtype)
        write_atomically(path, header, blobs)
        n_float = sum(int(np.prod(np.shape(v))) for k, v in tensors.items() if np.asarray(v).dtype.kind == "f")
        print("wrote %s: kind %s, %d tensors, %s parameters, %s bytes"
              % (path, kind, len(tensors), format(n_float, ","), format(len(header) + sum(b.nbytes for b in blobs), ",")))
        return 0
    except ConvertError as e:
        print("convert.py: error: %s" % e, file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
