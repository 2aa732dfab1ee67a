#!/usr/bin/python3
"""convert.py pointe: Point-E .pt state dicts (torch.save of {name: tensor}, as
point_e/models/download.py fetches them) -> upsampler.safetensors (buffers kept) and
the plain base40M-textvec -> kind pointe-base; C++ forwards against PyTorch; refusals."""
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import models  # noqa: E402
import testlib  # noqa: E402


def main():
    args = testlib.parse_args()
    ck = testlib.Checks("convert.pointe")
    d = testlib.tempdir(args, "pointe")
    W, L, H = 32, 2, 4
    n_new, n_low, grid_dim = 48, 24, 64

    print("upsample_40m.pt -> upsampler")
    up = models.randomize(models.Upsampler(W, L, H, grid_dim=grid_dim), seed=11).eval()
    pt = os.path.join(d, "upsample_40m.pt")
    torch.save(up.state_dict(), pt)
    testlib.convert("pointe", pt, "--heads", H, "--n-points", n_new, "--cond-points", n_low, "--out", d + os.sep,
                    subprocess_=True)
    out = os.path.join(d, "upsampler.safetensors")
    kind, cfg = testlib.config_of(out)
    ck.equal("kind", kind, "upsampler")
    ck.equal("config width/layers/heads/n_points/cond_points/grid_tokens",
             [cfg["width"], cfg["layers"], cfg["heads"], cfg["n_points"], cfg["cond_points"], cfg["grid_tokens"]],
             [W, L, H, n_new, n_low, 256])
    tensors, _ = testlib.load_safetensors(out)
    sd = up.state_dict()
    ck.equal("every state dict entry, buffers included", sorted(tensors), sorted(sd))
    ck.equal("buffers first, as in the state dict", list(tensors)[:2], ["channel_scales", "channel_biases"])
    ck.true("values copied exactly", all(np.array_equal(tensors[k], sd[k].numpy()) for k in sd))
    g = torch.Generator().manual_seed(5)
    x = torch.randn(2, 6, n_new, generator=g)
    t = torch.tensor([800, 20])
    low = torch.cat([0.4 * torch.randn(2, 3, n_low, generator=g), 255 * torch.rand(2, 3, n_low, generator=g)], 1)
    with torch.no_grad():
        ref = up(x, t, low).numpy()
    r = testlib.forward(args.bpc_forward, "upsampler", out, {"x": x.numpy(), "t": t.numpy(), "low_res": low.numpy()},
                        d, "up")
    ck.close("upsampler forward (zero grid, raw low_res)", r["out"], ref)

    print("base_40m_textvec.pt -> pointe-base")
    N = 40
    base = models.randomize(models.PointETextVec(W, L, H, N, ctrl=False), seed=12).eval()
    pt = os.path.join(d, "base_40m_textvec.pt")
    torch.save(base.state_dict(), pt)
    testlib.convert("pointe", pt, "--heads", H, "--n-points", N, "--out", d + os.sep, quiet=True)
    out = os.path.join(d, "pointe-base40m-textvec.safetensors")
    ck.true("conventional name", os.path.exists(out))
    kind, cfg = testlib.config_of(out)
    ck.equal("kind", kind, "pointe-base")
    ck.equal("config model", cfg["model"], "base40M-textvec")
    tensors, _ = testlib.load_safetensors(out)
    ck.equal("every state dict entry", sorted(tensors), sorted(base.state_dict()))
    x = torch.randn(2, 6, N, generator=g)
    t = torch.tensor([1023, 3])
    emb = torch.randn(2, 768, generator=g)
    emb = emb / emb.norm(dim=1, keepdim=True)
    with torch.no_grad():
        ref = base(x, t, emb).numpy()
    r = testlib.forward(args.bpc_forward, "pointe-base", out, {"x": x.numpy(), "t": t.numpy(),
                                                               "embeddings": emb.numpy()}, d, "base")
    ck.close("plain base40M-textvec forward", r["out"], ref)

    print("bf16 storage")
    out_b = os.path.join(d, "up-bf16.safetensors")
    testlib.convert("pointe", os.path.join(d, "upsample_40m.pt"), "--heads", H, "--n-points", n_new,
                    "--cond-points", n_low, "--dtype", "bf16", "--out", out_b, quiet=True)
    tb, _ = testlib.load_safetensors(out_b)
    rel = max(float(np.max(np.abs(tb[k] - sd[k].numpy()) / (np.abs(sd[k].numpy()) + 1e-30))) for k in sd)
    ck.true("bf16 values within 2^-8 relative", rel <= 2 ** -8, "max rel %.3g" % rel)

    print("refusals")
    sd_bad = dict(up.state_dict())
    del sd_bad["channel_biases"]
    torch.save(sd_bad, os.path.join(d, "bad.pt"))
    p = testlib.convert("pointe", os.path.join(d, "bad.pt"), "--heads", H, "--out", os.path.join(d, "x.safetensors"),
                        expect=2, quiet=True)
    ck.true("missing buffer named", "channel_biases" in p.stderr)
    clip = models.Clip(16, 1, 2, 8, vocab=600, context=8)
    torch.save(clip.state_dict(), os.path.join(d, "clip.pt"))
    p = testlib.convert("pointe", os.path.join(d, "clip.pt"), expect=2, quiet=True)
    ck.true("a CLIP state dict refused, pointing at 'clip'", "convert.py clip" in p.stderr)
    inp = models.PointETextVec(W, L, H, N, ctrl=True)
    torch.save(inp.state_dict(), os.path.join(d, "inpaint.pt"))
    p = testlib.convert("pointe", os.path.join(d, "inpaint.pt"), expect=2, quiet=True)
    ck.true("an Inpaint-E state dict refused, pointing at 'bpcdiff'", "convert.py bpcdiff" in p.stderr)
    if not args.keep:
        import shutil
        shutil.rmtree(d)
    ck.finish()


if __name__ == "__main__":
    main()
