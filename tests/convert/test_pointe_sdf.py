#!/usr/bin/python3
"""convert.py pointe-sdf: a Point-E sdf.pt state dict (torch.save of {name: tensor}, as
point_e/models/download.py fetches it) -> sdf.safetensors (kind pointe-sdf); the C++
encoder latents and SDF against PyTorch; refusals naming the tensor."""
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import models  # noqa: E402
import testlib  # noqa: E402


def main():
    args = testlib.parse_args()
    ck = testlib.Checks("convert.pointe_sdf")
    d = testlib.tempdir(args, "pointe-sdf")
    W, LE, HE, LD, HD = 32, 3, 4, 2, 2
    net = models.randomize(models.SdfModel(W, LE, HE, LD, HD), seed=31).eval()
    pt = os.path.join(d, "sdf.pt")
    torch.save(net.state_dict(), pt)
    testlib.convert("pointe-sdf", pt, "--encoder-heads", HE, "--decoder-heads", HD, "--n-ctx", 96,
                    "--out", d + os.sep, subprocess_=True)
    out = os.path.join(d, "sdf.safetensors")
    ck.true("conventional name", os.path.exists(out))
    kind, cfg = testlib.config_of(out)
    ck.equal("kind", kind, "pointe-sdf")
    ck.equal("config width/layers/heads/n_ctx",
             [cfg["width"], cfg["encoder_layers"], cfg["encoder_heads"], cfg["decoder_layers"], cfg["decoder_heads"],
              cfg["n_ctx"]], [W, LE, HE, LD, HD, 96])
    tensors, _ = testlib.load_safetensors(out)
    sd = net.state_dict()
    ck.equal("every state dict entry", sorted(tensors), sorted(sd))
    ck.true("values copied exactly", all(np.array_equal(tensors[k], sd[k].numpy()) for k in sd))
    g = torch.Generator().manual_seed(7)
    clouds = 0.45 * (2 * torch.rand(2, 3, 96, generator=g) - 1)
    queries = 0.55 * (2 * torch.rand(2, 3, 70, generator=g) - 1)
    with torch.no_grad():
        lat, ref = net(queries, clouds)
    r = testlib.forward(args.bpc_forward, "pointe-sdf", out, {"clouds": clouds.numpy(), "queries": queries.numpy()},
                        d, "sdf")
    if r is not None:
        ck.close("encoder latents", r["latents"], lat.numpy())
        ck.close("sdf at random queries", r["sdf"], ref.numpy())

    print("refusals")
    bad = dict(net.state_dict())
    del bad["decoder.resblocks.1.ln_3.bias"]
    torch.save(bad, os.path.join(d, "bad.pt"))
    p = testlib.convert("pointe-sdf", os.path.join(d, "bad.pt"), "--out", os.path.join(d, "x.safetensors"),
                        expect=2, quiet=True)
    ck.true("missing tensor named", "decoder.resblocks.1.ln_3.bias" in p.stderr)
    bad = dict(net.state_dict())
    bad["output_proj.weight"] = torch.zeros(2, W)
    torch.save(bad, os.path.join(d, "bad2.pt"))
    p = testlib.convert("pointe-sdf", os.path.join(d, "bad2.pt"), "--out", os.path.join(d, "x.safetensors"),
                        expect=2, quiet=True)
    ck.true("mis-shaped tensor named", "output_proj.weight has shape [2, %d]" % W in p.stderr)
    up = models.Upsampler(W, 1, 2, grid_dim=16)
    torch.save(up.state_dict(), os.path.join(d, "up.pt"))
    p = testlib.convert("pointe-sdf", os.path.join(d, "up.pt"), expect=2, quiet=True)
    ck.true("a diffusion model refused, pointing at 'pointe'", "convert.py pointe" in p.stderr)
    ck.true("no partial output", not os.path.exists(os.path.join(d, "x.safetensors")))
    if not args.keep:
        import shutil
        shutil.rmtree(d)
    ck.finish()


if __name__ == "__main__":
    main()
