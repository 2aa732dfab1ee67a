#!/usr/bin/python3
"""One full-size BPCDiff-shaped conversion: a Lightning .ckpt with the released shapes
(width 512, 12 layers, 8 heads, 1024 points, cross-entity blocks with 1026x1026
zero_convs; 93,971,028 parameters, as the BPCDiff checkpoints) is generated in a temp dir,
converted with --keep-unused (the whole 376 MB state dict), loaded by the C++ InpaintE
loader and run once (guided, cached guidance) against PyTorch; then deleted. The
uncached and plain paths are covered at small size by test_bpcdiff.py."""
import os
import shutil
import sys
import time

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import models  # noqa: E402

torch.set_num_threads(max(1, min(4, os.cpu_count() or 1)))
import testlib  # noqa: E402

PARAMS = 93971028  # BPCDiff checkpoint: 40,333,836 (base40M-textvec) + 12 x 4,469,766 (control blocks)


def main():
    args = testlib.parse_args()
    ck = testlib.Checks("convert.bpcdiff_full")
    d = testlib.tempdir(args, "full")
    try:
        t0 = time.time()
        torch.manual_seed(0)
        net = models.PointETextVec(512, 12, 8, 1024, ctrl=True).eval()
        n = sum(p.numel() for p in net.parameters())
        ck.equal("parameters of the BPCDiff-shaped network", n, PARAMS)
        ck.equal("state dict tensors (158 + 240)", len(net.state_dict()), 398)
        with torch.no_grad():  # the default init leaves zero_conv random and LayerNorms trivial: vary them
            for name, p in net.named_parameters():
                if "ln" in name:
                    p.add_(0.1 * torch.randn_like(p))
                if "zero_conv.weight" in name:
                    p.mul_(0.5)
        ckpt = os.path.join(d, "chair.ckpt")
        torch.save({"epoch": 99, "global_step": 1, "pytorch-lightning_version": "2.0.9",
                    "state_dict": models.Spice(net).state_dict()}, ckpt)
        size = os.path.getsize(ckpt)
        print("  generated %s: %s bytes (released files: 376,037,797) in %.1f s" % (ckpt, format(size, ","),
                                                                                     time.time() - t0))
        ck.true("checkpoint size within 0.1% of the released files", abs(size - 376037797) < 376037797e-3)

        t1 = time.time()
        out = os.path.join(d, "inpaint-e-chair.safetensors")
        testlib.convert("bpcdiff", ckpt, "--category", "chair", "--keep-unused", "--out", out, subprocess_=True)
        print("  converted in %.1f s" % (time.time() - t1))
        os.unlink(ckpt)
        kind, cfg = testlib.config_of(out)
        ck.equal("config width/layers/heads/n_points", [cfg["width"], cfg["layers"], cfg["heads"], cfg["n_points"]],
                 [512, 12, 8, 1024])
        data_bytes = os.path.getsize(out)
        ck.true("file holds all 93,971,028 float32 values (375,884,112 bytes + header)",
                375884112 < data_bytes < 375884112 + 200000, format(data_bytes, ","))

        g = torch.Generator().manual_seed(1)
        x = torch.randn(1, 6, 1024, generator=g)
        t = torch.tensor([600])
        emb = torch.randn(1, 768, generator=g)
        emb = emb / emb.norm()
        guid = torch.cat([0.4 * torch.randn(1, 3, 1024, generator=g), 255 * torch.rand(1, 3, 1024, generator=g)], 1)
        t2 = time.time()
        with torch.no_grad():
            ref = net(x, t, emb, guid).numpy()
        print("  PyTorch guided forward: %.1f s" % (time.time() - t2))
        del net
        r = testlib.forward(args.bpc_forward, "inpaint-e", out, {"x": x.numpy(), "t": t.numpy(),
                                                                 "embeddings": emb.numpy(), "guidance": guid.numpy(),
                                                                 "guided_only": np.zeros(1, np.uint8)},
                            d, "full")
        ck.close("full-size guided forward (cached)", r["out"], ref)
    finally:
        shutil.rmtree(d, ignore_errors=True)
    ck.true("temp dir deleted", not os.path.exists(d))
    ck.finish()


if __name__ == "__main__":
    main()
