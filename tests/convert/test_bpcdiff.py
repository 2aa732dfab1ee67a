#!/usr/bin/python3
"""convert.py bpcdiff: a Lightning-style BlendedPC .ckpt ({"state_dict": {"model.…": tensor}})
-> inpaint-e-<C>.safetensors; C++ InpaintE (guided, cached + uncached, and plain with
--keep-unused) against the same network in PyTorch; f16 storage; refusals."""
import os
import sys
import types

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import models  # noqa: E402
import testlib  # noqa: E402


def lightning_checkpoint(net):
    """What a Lightning ModelCheckpoint(save_weights_only=True) writes, including a
    Lightning-owned object (pickled by class reference) that the converter cannot import."""
    mod = types.ModuleType("pytorch_lightning.utilities.parsing")

    class AttributeDict(dict):
        pass

    AttributeDict.__module__ = mod.__name__
    AttributeDict.__qualname__ = "AttributeDict"
    mod.AttributeDict = AttributeDict
    for name in ("pytorch_lightning", "pytorch_lightning.utilities"):
        sys.modules.setdefault(name, types.ModuleType(name))
    sys.modules[mod.__name__] = mod
    hp = AttributeDict(guidance_scale=3, cond_drop_prob=0.5)
    return {"epoch": 7, "global_step": 4200, "pytorch-lightning_version": "2.0.9",
            "state_dict": models.Spice(net).state_dict(),
            "loops": {"fit_loop": {"state_dict": {}, "epoch_progress": {"total": {"ready": 8}}}},
            "callbacks": {"ModelCheckpoint{'monitor': None, 'mode': 'min', 'every_n_train_steps': 0}":
                          {"best_model_score": None, "dirpath": "/tmp/ckpts", "best_k_models": {}}},
            "hyper_parameters": hp}


def inputs_for(w_in, n, b, seed):
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(b, 6, n, generator=g)
    t = torch.tensor([1023, 250, 0, 900][:b], dtype=torch.int64)
    emb = torch.randn(b, 768, generator=g)
    emb = emb / emb.norm(dim=1, keepdim=True)
    emb[-1] = 0  # the unconditional row of a CFG batch
    guid = torch.cat([0.4 * torch.randn(b, 3, n, generator=g), 255 * torch.rand(b, 3, n, generator=g)], dim=1)
    return x, t, emb, guid


def main():
    args = testlib.parse_args()
    ck = testlib.Checks("convert.bpcdiff")
    d = testlib.tempdir(args, "bpcdiff")
    W, L, H, N = 32, 2, 4, 40
    torch.manual_seed(0)
    net = models.randomize(models.PointETextVec(W, L, H, N, ctrl=True), seed=1).eval()
    ckpt = os.path.join(d, "chair.ckpt")
    torch.save(lightning_checkpoint(net), ckpt)

    x, t, emb, guid = inputs_for(6, N, 3, seed=2)
    with torch.no_grad():
        ref_guided = net(x, t, emb, guid).numpy()
        ref_plain = net(x, t, emb).numpy()
    feed = {"x": x.numpy(), "t": t.numpy(), "embeddings": emb.numpy(), "guidance": guid.numpy()}

    print("default conversion (backbone.resblocks dropped)")
    p = testlib.convert("bpcdiff", ckpt, "--category", "chair", "--heads", H, "--out", d + os.sep, subprocess_=True)
    ck.true("reports the Lightning stand-in it read", "pytorch_lightning.utilities.parsing.AttributeDict" in p.stderr)
    out = os.path.join(d, "inpaint-e-chair.safetensors")
    ck.true("conventional file name in a directory", os.path.exists(out))
    kind, cfg = testlib.config_of(out)
    tensors, _ = testlib.load_safetensors(out)
    ck.equal("kind", kind, "inpaint-e")
    ck.equal("config width/layers/heads/n_points/category",
             [cfg["width"], cfg["layers"], cfg["heads"], cfg["n_points"], cfg["category"]], [W, L, H, N, "chair"])
    sd = {k[len("model."):]: v for k, v in models.Spice(net).state_dict().items()}
    want = [k for k in sd if not k.startswith("backbone.resblocks.")]
    ck.equal("tensor names = state dict minus backbone.resblocks", sorted(tensors), sorted(want))
    ck.true("values copied exactly", all(np.array_equal(tensors[k], sd[k].numpy()) for k in want))
    r = testlib.forward(args.bpc_forward, "inpaint-e", out, feed, d, "guided")
    ck.close("guided forward (cached guidance)", r["out"], ref_guided)
    ck.close("guided forward (uncached)", r["out_uncached"], ref_guided)
    ck.true("no plain forward without --keep-unused", "out_plain" not in r)

    print("--keep-unused (plain Point-E blocks kept)")
    out_k = os.path.join(d, "keep.safetensors")
    testlib.convert("bpcdiff", ckpt, "--category", "chair", "--heads", H, "--keep-unused", "--out", out_k, quiet=True)
    r = testlib.forward(args.bpc_forward, "inpaint-e", out_k, feed, d, "keep")
    ck.close("guided forward", r["out"], ref_guided)
    ck.close("plain forward over backbone.resblocks", r["out_plain"], ref_plain)
    tk, _ = testlib.load_safetensors(out_k)
    ck.equal("every state dict tensor kept", sorted(tk), sorted(sd))

    print("--dtype f16")
    out_h = os.path.join(d, "half.safetensors")
    testlib.convert("bpcdiff", ckpt, "--category", "chair", "--heads", H, "--dtype", "f16", "--out", out_h, quiet=True)
    net_h = models.PointETextVec(W, L, H, N, ctrl=True).eval()
    net_h.load_state_dict({k: v.half().float() for k, v in net.state_dict().items()})
    with torch.no_grad():
        ref_h = net_h(x, t, emb, guid).numpy()
    r = testlib.forward(args.bpc_forward, "inpaint-e", out_h, feed, d, "half")
    ck.close("guided forward vs f16-rounded PyTorch weights", r["out"], ref_h)
    ck.true("f16 file is about half the size", os.path.getsize(out_h) < 0.55 * os.path.getsize(out))

    print("extras, refusals")
    bad = lightning_checkpoint(net)
    bad["state_dict"]["model.some_new_head.weight"] = torch.zeros(3)
    torch.save(bad, os.path.join(d, "extra.ckpt"))
    p = testlib.convert("bpcdiff", os.path.join(d, "extra.ckpt"), "--category", "chair", "--heads", H,
                        "--out", os.path.join(d, "extra.safetensors"), quiet=True)
    ck.true("reports extra tensors", "model.some_new_head.weight" in p.stderr)
    del bad["state_dict"]["model.backbone.ctrl_resblocks.1.attn.zero_conv.bias"]
    torch.save(bad, os.path.join(d, "missing.ckpt"))
    p = testlib.convert("bpcdiff", os.path.join(d, "missing.ckpt"), "--category", "chair", "--heads", H,
                        "--out", os.path.join(d, "x.safetensors"), expect=2, quiet=True)
    ck.true("missing tensor named", "backbone.ctrl_resblocks.1.attn.zero_conv.bias" in p.stderr)
    ck.true("nothing written on failure", not os.path.exists(os.path.join(d, "x.safetensors")))
    bad = lightning_checkpoint(net)
    bad["state_dict"]["model.backbone.ctrl_resblocks.0.attn.c_q2.weight"] = torch.zeros(W, W + 1)
    torch.save(bad, os.path.join(d, "shape.ckpt"))
    p = testlib.convert("bpcdiff", os.path.join(d, "shape.ckpt"), "--category", "chair", "--heads", H,
                        "--out", os.path.join(d, "x.safetensors"), expect=2, quiet=True)
    ck.true("wrong shape named", "c_q2.weight has shape [32, 33]" in p.stderr)
    plain = models.randomize(models.PointETextVec(W, L, H, N, ctrl=False), seed=3)
    torch.save(plain.state_dict(), os.path.join(d, "base_40m_textvec.pt"))
    p = testlib.convert("bpcdiff", os.path.join(d, "base_40m_textvec.pt"), "--category", "chair",
                        "--out", os.path.join(d, "x.safetensors"), expect=2, quiet=True)
    ck.true("Point-E .pt refused, pointing at 'pointe'", "convert.py pointe" in p.stderr, p.stderr.strip()[-90:])
    p = testlib.convert("pointe", ckpt, "--out", os.path.join(d, "x.safetensors"), expect=2, quiet=True)
    ck.true("'pointe' refuses the .ckpt, pointing at 'bpcdiff'", "convert.py bpcdiff" in p.stderr)
    with open(os.path.join(d, "junk.ckpt"), "wb") as f:
        f.write(b"not a checkpoint at all")
    p = testlib.convert("bpcdiff", os.path.join(d, "junk.ckpt"), "--category", "chair", expect=2, quiet=True)
    ck.true("non-PyTorch file refused", "not a PyTorch file" in p.stderr)
    if not args.keep:
        import shutil
        shutil.rmtree(d)
    ck.finish()


if __name__ == "__main__":
    main()
