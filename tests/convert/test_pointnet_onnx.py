#!/usr/bin/python3
"""convert.py pointnet-onnx: ONNX graphs exported by torch.onnx.export (opset 11, input
'point' [1,3,N], outputs 'pred', 'trans', as ailia's <category>_100.onnx) from a module
with fxia22's PointNetDenseCls structure, once with the exporter's eval-mode Conv+BN
folding and once with every BatchNorm kept. C++ PointNetSeg against PyTorch."""
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import models  # noqa: E402
import testlib  # noqa: E402

try:
    import onnx  # noqa: F401
except ImportError:
    print("python3-onnx is not installed (scripts/setup.sh installs it): skipped")
    sys.exit(77)


def export(net, path, mode):
    x = torch.randn(1, 3, 100)
    torch.onnx.export(net, x, path, opset_version=11, training=mode, do_constant_folding=True,
                      input_names=["point"], output_names=["pred", "trans"],
                      dynamic_axes={"point": {2: "n"}, "pred": {1: "n"}})


def main():
    args = testlib.parse_args()
    ck = testlib.Checks("convert.pointnet_onnx")
    d = testlib.tempdir(args, "pointnet")
    k = 4
    net = models.randomize(models.PointNetDenseCls(k), seed=31, scale=1.5).eval()
    g = torch.Generator().manual_seed(32)
    pts = torch.rand(700, 3, generator=g) - 0.5
    pts = pts / pts.norm(dim=1).max()
    with torch.no_grad():
        ref_logp, ref_trans = net(pts.t()[None])
    ref_logp, ref_trans = ref_logp[0].numpy(), ref_trans[0].numpy()
    sd = net.state_dict()

    for label, mode, folded in (("BatchNorm folded by the exporter (eval mode)", torch.onnx.TrainingMode.EVAL, True),
                                ("BatchNorm kept (TrainingMode.PRESERVE)", torch.onnx.TrainingMode.PRESERVE, False)):
        print(label)
        path = os.path.join(d, "chair_100.onnx")
        export(net, path, mode)
        out = os.path.join(d, "pointnet-seg-chair.safetensors")
        testlib.convert("pointnet-onnx", path, "--category", "chair", "--out", d + os.sep, subprocess_=folded,
                        quiet=not folded)
        kind, cfg = testlib.config_of(out)
        ck.equal("kind / k / category", [kind, cfg["k"], cfg["category"]], ["pointnet-seg", k, "chair"])
        if folded:
            ck.true("folding detected (the 9 conv BatchNorms; fc ones stay)", len(cfg["bn_folded"]) == 9 and "feat.stn.bn4" not in cfg["bn_folded"], str(cfg["bn_folded"]))
        else:
            ck.equal("no folding detected", cfg["bn_folded"], [])
            t, _ = testlib.load_safetensors(out)
            want = [n for n in sd if not n.endswith("num_batches_tracked")]
            ck.equal("fxia22 names", sorted(t), sorted(want))
            ck.true("initializers mapped to the right names", all(np.array_equal(t[n], sd[n].numpy()) for n in want))
        r = testlib.forward(args.bpc_forward, "pointnet-seg", out, {"points": pts.numpy()}, d, "seg")
        ck.close("log_probs ('pred')", r["log_probs"], ref_logp)
        ck.close("trans", r["trans"], ref_trans)
        agree = float(np.mean(r["labels"] == ref_logp.argmax(1)))
        ck.true("labels = argmax of PyTorch", agree == 1.0, "%.4f agree" % agree)

    print("refusals")
    p = testlib.convert("pointnet-onnx", os.path.join(d, "chair_100.onnx"), "--category", "table",
                        "--out", os.path.join(d, "x.safetensors"), expect=2, quiet=True)
    ck.true("k = 4 file refused for table (3 parts)", "a table has 3" in p.stderr)
    with open(os.path.join(d, "junk.onnx"), "wb") as f:
        f.write(b"\x08\x07garbage")
    p = testlib.convert("pointnet-onnx", os.path.join(d, "junk.onnx"), "--category", "chair", expect=2, quiet=True)
    ck.true("non-PointNet ONNX refused", "convert.py: error" in p.stderr)
    if not args.keep:
        import shutil
        shutil.rmtree(d)
    ck.finish()


if __name__ == "__main__":
    main()
