#!/usr/bin/python3
"""Export a training run (scripts/train/train.py) to the engine's weight files.

  export.py --run DIR --out MODELS_DIR [--weights ema|raw] [--dtype f16|f32]
            [--categories chair,table,lamp]

Writes into MODELS_DIR (the layout of docs/architecture.md "Weight files"):
  inpaint-e-<C>.safetensors    kind inpaint-e: the one multi-category model, copied per
                               category (identical bytes); names = our state_dict keys =
                               BlendedPC's, no backbone.resblocks
  clip-vit-l14-text.safetensors kind clip-text: the text tower with its BPE merges as the U8
                               tensor `bpe_merges` (the engine's tokenizer reads them)
  pointnet-seg-<C>.safetensors kind pointnet-seg, from DIR/seg-<C>.pt when present
Floats are stored as F16 by default so every file stays under 4 MiB; the engine widens
them to float32 on load. The safetensors writer is scripts/convert.py's.

  upsampler.safetensors        kind upsampler, from DIR/upsample.pt (EMA): Point-E's upsample
                               names (buffers channel_scales / channel_biases first), config
                               width / layers / heads / n_points / cond_points / grid_tokens
  pointnet-cls-furniture.safetensors kind pointnet-cls, from DIR/cls.pt: config n_classes and
                               class_names (the class-name -> index map)
  sdf.safetensors              kind point-e-sdf, from DIR/sdf.pt (EMA)
Each is written when its checkpoint is in DIR; a folder without ckpt.pt exports only those.
"""
import argparse
import importlib.util
import json
import os
import sys
from collections import OrderedDict

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, HERE)

import numpy as np  # noqa: E402
import torch  # noqa: E402

import bpe  # noqa: E402
import furniture as F  # noqa: E402
import model as M  # noqa: E402

LIMIT = 4 * 1024 * 1024


def _convert_module():
    spec = importlib.util.spec_from_file_location("bpc_convert", os.path.join(ROOT, "scripts", "convert.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def write(path, kind, config, tensors, dtype):
    cv = _convert_module()
    meta = OrderedDict([("format", cv.FORMAT), ("kind", kind), ("config", json.dumps(config))])
    header, blobs = cv.safetensors_bytes(tensors, meta, dtype)
    cv.write_atomically(path, header, blobs)
    size = len(header) + sum(b.nbytes for b in blobs)
    print("wrote %s: kind %s, %d tensors, %s bytes%s" % (path, kind, len(tensors), format(size, ","),
                                                        "  (OVER 4 MiB)" if size > LIMIT else ""))
    return size


def np_state(sd):
    return OrderedDict((k, v.detach().cpu().numpy()) for k, v in sd.items())


def load_run(run, weights="ema"):
    """(cfg, merges, InpaintE, ClipText) of a run folder, in eval mode."""
    st = torch.load(os.path.join(run, "ckpt.pt"), map_location="cpu")
    cfg, merges = st["config"], st["merges"]
    tok = bpe.Tokenizer(merges)
    net, clip = M.build_models(cfg, tok.vocab_size)
    if weights == "ema" and st.get("ema"):
        net.load_state_dict(st["ema"][0])
        clip.load_state_dict(st["ema"][1])
    else:
        net.load_state_dict(st["model"])
        clip.load_state_dict(st["text"])
    net.eval()
    clip.eval()
    return cfg, merges, net, clip, st


def inpaint_tensors(net):
    """Our state_dict in the loader's request order (inpaint_e.cpp load_inpaint_e_weights)."""
    sd = np_state(net.state_dict())
    order = ["time_embed.c_fc.weight", "time_embed.c_fc.bias", "time_embed.c_proj.weight", "time_embed.c_proj.bias",
             "ln_pre.weight", "ln_pre.bias"]
    for i in range(net.cfg["layers"]):
        p = "backbone.ctrl_resblocks.%d." % i
        for n in ("attn.c_proj", "attn.c_kv", "attn.c_q1", "attn.c_q2", "attn.zero_conv", "ln_1", "mlp.c_fc",
                  "mlp.c_proj", "ln_2", "ln1_guidance"):
            order += [p + n + ".weight", p + n + ".bias"]
    order += ["ln_post.weight", "ln_post.bias", "input_proj.weight", "input_proj.bias", "output_proj.weight",
              "output_proj.bias", "clip_embed.weight", "clip_embed.bias"]
    assert sorted(order) == sorted(sd), set(order) ^ set(sd)
    return OrderedDict((k, sd[k]) for k in order)


def clip_tensors(clip, merges):
    sd = np_state(clip.state_dict())
    out = OrderedDict((k, v) for k, v in sd.items())
    out["bpe_merges"] = np.frombuffer(merges.encode("utf-8"), np.uint8).copy()
    return out


def seg_tensors(net):
    return np_state(net.state_dict())  # fxia22 names; num_batches_tracked stays I64


CLS_FILE, UPSAMPLER_FILE, SDF_FILE = "pointnet-cls-furniture.safetensors", "upsampler.safetensors", "sdf.safetensors"


def export_extra(run, out, weights="ema", dtype="f16"):
    """The upsampler, the shape classifier and the SDF model of a run folder, where present."""
    sizes = {}
    up = os.path.join(run, "upsample.pt")
    if os.path.exists(up):
        st = torch.load(up, map_location="cpu")
        c = st["config"]
        net = M.Upsampler(c["width"], c["layers"], c["heads"], c["n_points"], c["cond_points"], c["grid_tokens"],
                          c["grid_dim"])
        net.load_state_dict(st["ema"][0] if weights == "ema" else st["model"])
        ucfg = OrderedDict(width=c["width"], layers=c["layers"], heads=c["heads"], n_points=c["n_points"],
                           cond_points=c["cond_points"], grid_tokens=c["grid_tokens"], schedule="linear",
                           trained_steps=st["step"], trained_minutes=round(st["seconds"] / 60, 1), weights=weights,
                           source="scripts/train (procedural furniture)", train_config=c)
        p = os.path.join(out, UPSAMPLER_FILE)
        sizes[p] = write(p, "upsampler", ucfg, np_state(net.state_dict()), dtype)
    cp = os.path.join(run, "cls.pt")
    if os.path.exists(cp):
        st = torch.load(cp, map_location="cpu")
        net = M.PointNetCls(len(st["classes"]))
        net.load_state_dict(st["model"])
        ccfg = OrderedDict(n_classes=len(st["classes"]), class_names=list(st["classes"]),
                           n_points=max(int(v) for v in str(st["config"]["cls_points"]).split(",")),
                           input="center_in_unit_sphere of a ShapeTalk-frame (Y up) cloud",
                           trained_steps=st["step"], trained_minutes=round(st["seconds"] / 60, 1),
                           source="scripts/train (procedural furniture)", train_config=st["config"])
        p = os.path.join(out, CLS_FILE)
        sizes[p] = write(p, "pointnet-cls", ccfg, np_state(net.state_dict()), dtype)
    sp = os.path.join(run, "sdf.pt")
    if os.path.exists(sp):
        st = torch.load(sp, map_location="cpu")
        net = M.sdf_from_config(st["config"])
        net.load_state_dict(st["ema"][0] if weights == "ema" else st["model"])
        p = os.path.join(out, SDF_FILE)
        sizes[p] = write(p, M.SDF_KIND, M.sdf_file_config(st["config"], st["step"], st["seconds"]),
                         np_state(net.state_dict()), dtype)
    return sizes


def export_run(run, out, weights="ema", dtype="f16", categories=("chair", "table", "lamp")):
    os.makedirs(out, exist_ok=True)
    sizes = export_extra(run, out, weights, dtype)
    if not os.path.exists(os.path.join(run, "ckpt.pt")):
        return sizes
    cfg, merges, net, clip, st = load_run(run, weights)
    it = inpaint_tensors(net)
    icfg = OrderedDict(width=cfg["width"], layers=cfg["layers"], heads=cfg["heads"], n_points=cfg["points"],
                       clip_dim=cfg["embed_dim"], trained_steps=st["step"], trained_minutes=round(st["seconds"] / 60, 1),
                       weights=weights, source="scripts/train (procedural furniture)",
                       categories=list(categories), train_config=cfg)
    for c in categories:
        p = os.path.join(out, "inpaint-e-%s.safetensors" % c)
        sizes[p] = write(p, "inpaint-e", OrderedDict(icfg, category=c), it, dtype)
    tok = bpe.Tokenizer(merges)
    ccfg = OrderedDict(clip.cfg)
    ccfg["vocab"] = tok.vocab_size
    ccfg["merges"] = len(tok.merges)
    ccfg["source"] = "scripts/train (BPE learned from the furniture prompt corpus)"
    p = os.path.join(out, "clip-vit-l14-text.safetensors")
    sizes[p] = write(p, "clip-text", ccfg, clip_tensors(clip, merges), dtype)
    for c in categories:
        sp = os.path.join(run, "seg-%s.pt" % c)
        if not os.path.exists(sp):
            print("note: no %s: pointnet-seg-%s.safetensors not written" % (sp, c))
            continue
        s = torch.load(sp, map_location="cpu")
        seg = M.PointNetSeg(len(F.PARTS[c]))
        seg.load_state_dict(s["model"])
        scfg = OrderedDict(k=len(F.PARTS[c]), category=c, parts=F.PARTS[c], trained_steps=s["step"],
                           source="scripts/train (procedural furniture)")
        p = os.path.join(out, "pointnet-seg-%s.safetensors" % c)
        sizes[p] = write(p, "pointnet-seg", scfg, seg_tensors(seg), dtype)
    return sizes


def read(path):
    """(tensors as float32 numpy, kind, config) of a weight file."""
    t, meta = _convert_module().read_safetensors(path)
    t = OrderedDict((k, v.astype(np.float32) if v.dtype.kind == "f" else v) for k, v in t.items())
    return t, meta.get("kind"), json.loads(meta.get("config", "{}"))


def load_into(module, tensors, skip=()):
    sd = module.state_dict()
    missing = [k for k in sd if k not in tensors]
    extra = [k for k in tensors if k not in sd and k not in skip]
    if missing or extra:
        raise SystemExit("weight file does not match the network: missing %s, extra %s" % (missing[:5], extra[:5]))
    module.load_state_dict(OrderedDict((k, torch.from_numpy(np.array(tensors[k])).to(sd[k].dtype)) for k in sd))
    return module.eval()


def load_exported(models_dir, category="chair"):
    """PyTorch networks holding exactly the weights of exported files (F16 widened):
    (InpaintE, ClipText, Tokenizer, PointNetSeg or None)."""
    t, kind, cfg = read(os.path.join(models_dir, "inpaint-e-%s.safetensors" % category))
    net = M.InpaintE(cfg["width"], cfg["layers"], cfg["heads"], cfg["n_points"], cfg["clip_dim"])
    load_into(net, t)
    t, kind, ccfg = read(os.path.join(models_dir, "clip-vit-l14-text.safetensors"))
    merges = bytes(t["bpe_merges"]).decode("utf-8")
    tok = bpe.Tokenizer(merges)
    clip = M.ClipText(tok.vocab_size, ccfg["width"], ccfg["layers"], ccfg["heads"], ccfg["embed_dim"],
                      ccfg.get("context", 77))
    load_into(clip, t, skip=("bpe_merges",))
    seg = None
    sp = os.path.join(models_dir, "pointnet-seg-%s.safetensors" % category)
    if os.path.exists(sp):
        t, kind, scfg = read(sp)
        seg = load_into(M.PointNetSeg(int(scfg["k"])), t)
    return net, clip, tok, seg


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", required=True, help="training run folder (ckpt.pt, seg-<C>.pt)")
    ap.add_argument("--out", required=True, help="models folder to write")
    ap.add_argument("--weights", choices=["ema", "raw"], default="ema")
    ap.add_argument("--dtype", choices=["f16", "f32"], default="f16")
    ap.add_argument("--categories", default="chair,table,lamp")
    a = ap.parse_args(argv)
    sizes = export_run(a.run, a.out, a.weights, a.dtype, a.categories.split(","))
    over = [p for p, s in sizes.items() if s > LIMIT]
    if over:
        print("export.py: error: over 4 MiB: %s (use --dtype f16 or a smaller config)" % ", ".join(over),
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
