#!/usr/bin/python3
"""scripts/get-models.sh after the download: --from-dir with small stand-ins under the real
download names (chair.ckpt, chair_100.onnx, upsample_40m.pt, base_40m_textvec.pt, sdf.pt, ViT-L-14.pt, ViT-B-32.pt,
bpe_simple_vocab_16e6.txt.gz, best_model.pkl + class_name_to_idx.pkl). Width 64 with head
dim 64, so the script's default heads (width / 64) are right, as for the real files. Checks
the models directory it fills, that 'blendedpc info' ran on each file (when the CLI is
built) and that the converted files load in C++."""
import gzip
import os
import pickle
import shutil
import subprocess
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import models  # noqa: E402
import testlib  # noqa: E402


def main():
    args = testlib.parse_args()
    ck = testlib.Checks("convert.get_models")
    d = testlib.tempdir(args, "getmodels")
    src = os.path.join(d, "downloads")
    out = os.path.join(d, "models")
    os.makedirs(src)
    W, L = 64, 1

    torch.save({"state_dict": models.Spice(models.randomize(models.PointETextVec(W, L, 1, 30), 1)).state_dict()},
               os.path.join(src, "chair.ckpt"))
    torch.save(models.randomize(models.Upsampler(W, L, 1, grid_dim=32), 2).state_dict(),
               os.path.join(src, "upsample_40m.pt"))
    torch.save(models.randomize(models.PointETextVec(W, L, 1, 30, ctrl=False), 7).state_dict(),
               os.path.join(src, "base_40m_textvec.pt"))
    torch.save(models.randomize(models.SdfModel(W, 1, 1, 1, 1), 8).state_dict(), os.path.join(src, "sdf.pt"))
    fx = os.environ.get("BLENDEDPC_FIXTURES") or os.path.join(testlib.ROOT, "..", "shared", "fixtures")
    gz = os.path.join(fx, "tokenizer", "bpe_simple_vocab_16e6.txt.gz")
    if os.path.exists(gz):
        shutil.copy(gz, os.path.join(src, "bpe_simple_vocab_16e6.txt.gz"))
        vocab = 49408
    else:
        merges = ["%s %s" % (a, b) for a in "abcdefgh" for b in "abcdefgh"]
        with gzip.open(os.path.join(src, "bpe_simple_vocab_16e6.txt.gz"), "wt") as f:
            f.write("#version: 0.2\n" + "\n".join(merges) + "\n")
        vocab = 514 + len(merges)
    for name, visual in (("ViT-L-14.pt", (64, 1, 1, 14, 28)), ("ViT-B-32.pt", (64, 1, 1, 32, 64))):
        net = models.randomize(models.Clip(W, L, 1, 32, vocab=vocab, visual=visual), 3).eval()
        tr = torch.jit.trace(net, (torch.zeros(1, 77, dtype=torch.int64), torch.zeros(1, 3, visual[4], visual[4])),
                             check_trace=False)
        torch.jit.save(tr.half(), os.path.join(src, name))
    seg = models.randomize(models.PointNetDenseCls(4), 4).eval()
    torch.onnx.export(seg, torch.randn(1, 3, 50), os.path.join(src, "chair_100.onnx"), opset_version=11,
                      input_names=["point"], output_names=["pred", "trans"], dynamic_axes={"point": {2: "n"}})
    torch.save(models.randomize(models.PointcloudClassifier(30), 5).eval(), os.path.join(src, "best_model.pkl"))
    partseg = os.path.join(src, "part_predictors")
    os.makedirs(partseg)
    torch.save(seg.state_dict(), os.path.join(partseg, "best_seg_model_chair.pth"))

    cmd = ["bash", os.path.join(testlib.ROOT, "scripts", "get-models.sh"), "--from-dir", src, "--models", out,
           "--categories", "chair", "--skip-sha256",
           "--changeit3d-part-predictors", partseg]
    have_cli = bool(args.blendedpc) and os.path.exists(args.blendedpc)
    if have_cli:
        cmd += ["--blendedpc", args.blendedpc]
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    print("    " + (p.stdout + p.stderr).strip().replace("\n", "\n    ")[-3000:])
    ck.equal("get-models.sh exit status", p.returncode, 0)
    want = {"inpaint-e-chair.safetensors": "inpaint-e", "pointnet-seg-chair.safetensors": "pointnet-seg",
            "upsampler.safetensors": "upsampler", "clip-vit-l14-text.safetensors": "clip-text",
            "pointe-base40m-textvec.safetensors": "pointe-base", "sdf.safetensors": "pointe-sdf",
            "clip-vit-b32.safetensors": "clip", "pointnet-cls-shapetalk.safetensors": "pointnet-cls",
            "changeit3d-partseg-chair.safetensors": "pointnet-seg"}
    ck.equal("models directory", sorted(os.listdir(out)), sorted(want))
    for f, kind in want.items():
        if os.path.exists(os.path.join(out, f)):
            ck.equal("%s kind" % f, testlib.config_of(os.path.join(out, f))[0], kind)
    _, meta = testlib.load_safetensors(os.path.join(out, "clip-vit-l14-text.safetensors"))
    t, _ = testlib.load_safetensors(os.path.join(out, "clip-vit-l14-text.safetensors"))
    ck.equal("CLIP stored as f16 (exact: the archives are fp16)", str(t["token_embedding.weight"].dtype), "float16")
    if have_cli:
        ck.equal("'blendedpc info' ran on every file", p.stdout.count("== "), len(want))
        ck.true("info printed the kinds", all(("kind:       " + k) in p.stdout for k in set(want.values())))
    else:
        print("  (blendedpc CLI not built: the 'blendedpc info' step is not checked)")
    ck.true("--from-dir leaves the originals", os.path.exists(os.path.join(src, "chair.ckpt")))
    # The files load with the C++ loaders.
    g = torch.Generator().manual_seed(6)
    feed = {"x": torch.randn(1, 6, 30, generator=g).numpy(), "t": np.array([5]),
            "embeddings": np.zeros((1, 768), np.float32), "guidance": torch.randn(1, 6, 30, generator=g).numpy()}
    r = testlib.forward(args.bpc_forward, "inpaint-e", os.path.join(out, "inpaint-e-chair.safetensors"), feed, d, "ie")
    ck.true("inpaint-e-chair loads and runs", r is not None and np.all(np.isfinite(r["out"])))
    r = testlib.forward(args.bpc_forward, "pointnet-seg", os.path.join(out, "pointnet-seg-chair.safetensors"),
                        {"points": torch.rand(40, 3, generator=g).numpy()}, d, "seg")
    ck.true("pointnet-seg-chair loads and runs", r is not None and r["labels"].shape == (40,))
    r = testlib.forward(args.bpc_forward, "clip-text", os.path.join(out, "clip-vit-l14-text.safetensors"),
                        {"tokens": np.array([[vocab - 2, 5, vocab - 1] + [0] * 74], np.int32)}, d, "clip")
    ck.true("clip-vit-l14-text loads and runs", r is not None and np.all(np.isfinite(r["encode"])))
    r = testlib.forward(args.bpc_forward, "pointe-sdf", os.path.join(out, "sdf.safetensors"),
                        {"clouds": torch.rand(1, 3, 20, generator=g).numpy(),
                         "queries": torch.rand(1, 3, 9, generator=g).numpy()}, d, "sdf")
    ck.true("sdf loads and runs", r is not None and np.all(np.isfinite(r["sdf"])))
    if not args.keep:
        shutil.rmtree(d)
    ck.finish()


if __name__ == "__main__":
    main()
