#!/usr/bin/python3
"""convert.py clip: a TorchScript CLIP-like archive with the OpenAI names and fp16 weights
(what clip.load downloads), and Hugging Face CLIPModel folders (pytorch_model.bin with
position_ids; model.safetensors in F16) -> clip-text / clip-vision / clip files with the
tokenizer merges embedded. C++ text encoder (and tokenizer from the embedded merges)
against PyTorch and the tokenizer fixture; HF conversions equal the OpenAI one."""
import gzip
import json
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import models  # noqa: E402
import testlib  # noqa: E402


def fixtures_dir():
    return os.environ.get("BLENDEDPC_FIXTURES") or os.path.join(testlib.ROOT, "..", "shared", "fixtures")


def byte_chars():
    """CLIP's byte-to-unicode alphabet in id order (clip/simple_tokenizer.py bytes_to_unicode), written out for the test."""
    first = list(range(0x21, 0x7F)) + list(range(0xA1, 0xAD)) + list(range(0xAE, 0x100))
    rest = [b for b in range(256) if b not in first]
    return [chr(b) for b in first] + [chr(0x100 + i) for i in range(len(rest))]


def hf_tokenizer_files(folder, merges):
    with open(os.path.join(folder, "merges.txt"), "w", encoding="utf-8") as f:
        f.write("#version: 0.2\n" + "\n".join(merges) + "\n")
    chars = byte_chars()
    vocab = chars + [c + "</w>" for c in chars] + [m.replace(" ", "") for m in merges]
    vocab += ["<|startoftext|>", "<|endoftext|>"]
    with open(os.path.join(folder, "vocab.json"), "w", encoding="utf-8") as f:
        json.dump({t: i for i, t in enumerate(vocab)}, f, ensure_ascii=False)


def hf_config(folder, text_heads, vision_heads, act="quick_gelu"):
    cfg = {"architectures": ["CLIPModel"], "model_type": "clip",
           "text_config": {"num_attention_heads": text_heads, "hidden_act": act, "layer_norm_eps": 1e-5},
           "vision_config": {"num_attention_heads": vision_heads, "hidden_act": act, "layer_norm_eps": 1e-5}}
    with open(os.path.join(folder, "config.json"), "w") as f:
        json.dump(cfg, f)


def main():
    args = testlib.parse_args()
    ck = testlib.Checks("convert.clip")
    d = testlib.tempdir(args, "clip")
    gz = os.path.join(fixtures_dir(), "tokenizer", "bpe_simple_vocab_16e6.txt.gz")
    cases_path = os.path.join(fixtures_dir(), "tokenizer", "tokenizer_cases.json")
    if os.path.exists(gz):
        with gzip.open(gz, "rt", encoding="utf-8") as f:
            merges = f.read().split("\n")[1:1 + 48894]
        vocab = 49408
        with open(cases_path, encoding="utf-8") as f:
            text = f.read().strip()
        cases = json.loads(text) if text.startswith("[") else [json.loads(ln) for ln in text.splitlines() if ln.strip()]
    else:
        print("  (no fixtures: synthetic merges, tokenizer cases skipped)")
        letters = "abcdefghij"
        merges = ["%s %s" % (a, b) for a in letters for b in letters][:60]
        # In a folder of its own: beside the checkpoint the converter would find it
        # unasked, and the "no merges" refusal below would not be tested.
        os.makedirs(os.path.join(d, "merges"), exist_ok=True)
        gz = os.path.join(d, "merges", "bpe_simple_vocab_16e6.txt.gz")
        with gzip.open(gz, "wt", encoding="utf-8") as f:
            f.write("\"bpe_simple_vocab_16e6.txt#version: 0.2\n" + "\n".join(merges) + "\n")
        vocab = 512 + len(merges) + 2
        cases = []

    W, L, H, E = 32, 2, 4, 24
    WV, LV, HV, P, IMG = 48, 2, 4, 16, 64
    net = models.Clip(W, L, H, E, vocab=vocab, context=77, visual=(WV, LV, HV, P, IMG))
    models.randomize(net, seed=21)
    with torch.no_grad():  # the OpenAI archives hold fp16 weights: round, compute the reference in fp32
        for p in net.parameters():
            p.copy_(p.half().float())
    net.eval()
    g = torch.Generator().manual_seed(22)
    rows = []
    for c in cases[:12]:
        rows.append(c["tokens77"])
    while len(rows) < 3:
        n = int(torch.randint(1, 20, (1,), generator=g))
        ids = torch.randint(0, vocab - 2, (n,), generator=g).tolist()
        rows.append(([vocab - 2] + ids + [vocab - 1] + [0] * 77)[:77])
    tokens = torch.tensor(rows, dtype=torch.int64)
    img = torch.randn(2, 3, IMG, IMG, generator=g)
    with torch.no_grad():
        ref_text = net.encode_text(tokens).numpy()
        ref_img = net.encode_image(img).numpy()

    print("TorchScript archive (OpenAI names, fp16)")
    traced = torch.jit.trace(net, (tokens[:1], img[:1]), check_trace=False)
    traced = traced.half()
    pt = os.path.join(d, "ViT-B-32.pt")
    torch.jit.save(traced, pt)
    out_both = os.path.join(d, "both.safetensors")
    testlib.convert("clip", pt, "--tower", "both", "--merges", gz, "--heads", H, "--vision-heads", HV,
                    "--out", out_both, subprocess_=True)
    kind, cfg = testlib.config_of(out_both)
    ck.equal("kind (both towers)", kind, "clip")
    ck.equal("config heads (both towers: %d) / patch / image_size" % H, [cfg["heads"], cfg["patch"], cfg["image_size"]],
             [H, P, IMG])
    ck.equal("archive extras recorded, not stored", [cfg.get("context_length"), cfg.get("vocab_size")], [77, vocab])
    ob, _ = testlib.load_safetensors(out_both)
    sd = {k: v for k, v in net.state_dict().items() if k not in ("input_resolution", "context_length", "vocab_size")}
    ck.equal("tensor names = OpenAI state dict + bpe_merges", sorted(ob), sorted(list(sd) + ["bpe_merges"]))
    ck.true("fp16 values widened exactly", all(np.array_equal(ob[k], sd[k].numpy()) for k in sd))
    ck.equal("bpe_merges = merges text, no header", bytes(ob["bpe_merges"]).decode("utf-8"), "\n".join(merges) + "\n")

    feed = {"tokens": tokens.numpy().astype(np.int32)}
    if cases:
        feed["prompts"] = np.frombuffer(json.dumps([c["text"] for c in cases[:12]]).encode(), np.uint8)
    for label, path in (("both", out_both),):
        r = testlib.forward(args.bpc_forward, "clip", path, feed, d, label)
        ck.close("encode_text (%s file)" % label, r["encode"], ref_text)
        if cases:
            ck.equal("tokenizer from embedded merges = fixture tokens77", r["prompt_tokens"],
                     np.array([c["tokens77"] for c in cases[:12]], np.int32))
            ck.close("encode_text of the tokenized prompts", r["prompt_encode"], ref_text[:len(cases[:12])])

    out_text = os.path.join(d, "text.safetensors")
    testlib.convert("clip", pt, "--tower", "text", "--merges", gz, "--heads", H, "--out", out_text, quiet=True)
    kind, _ = testlib.config_of(out_text)
    ck.equal("kind (text)", kind, "clip-text")
    ot, _ = testlib.load_safetensors(out_text)
    ck.true("text file has no visual.*", not any(k.startswith("visual.") for k in ot))
    r = testlib.forward(args.bpc_forward, "clip-text", out_text, {"tokens": feed["tokens"]}, d, "text")
    ck.close("encode_text (clip-text file)", r["encode"], ref_text)

    out_vis = os.path.join(d, "vision.safetensors")
    testlib.convert("clip", pt, "--tower", "vision", "--vision-heads", HV, "--out", out_vis, quiet=True)
    kind, vcfg = testlib.config_of(out_vis)
    ck.equal("kind (vision)", kind, "clip-vision")
    ov, _ = testlib.load_safetensors(out_vis)
    ck.true("vision file: visual.* + logit_scale only", all(k.startswith("visual.") or k == "logit_scale" for k in ov))
    r = testlib.forward(args.bpc_forward, "clip-vision", out_vis, {"pixels": img.numpy()}, d, "vision")
    ck.close("encode_image (clip-vision file)", r["image_features"], ref_img)
    r = testlib.forward(args.bpc_forward, "clip", out_both, {"tokens": feed["tokens"], "pixels": img.numpy()}, d, "bothv")
    ck.close("encode_image (combined clip file)", r["image_features"], ref_img)
    ck.close("encode_text (combined clip file, same call)", r["encode"], ref_text)

    print("Hugging Face folders")
    hf = models.clip_to_hf(net.state_dict())
    a = os.path.join(d, "hf-bin")
    os.makedirs(a)
    hf_bin = dict(hf)
    hf_bin["text_model.embeddings.position_ids"] = torch.arange(77)[None]
    hf_bin["vision_model.embeddings.position_ids"] = torch.arange((IMG // P) ** 2 + 1)[None]
    torch.save(hf_bin, os.path.join(a, "pytorch_model.bin"))
    hf_config(a, H, HV)
    hf_tokenizer_files(a, merges)
    out_a = os.path.join(d, "hf-bin.safetensors")
    testlib.convert("clip", a, "--tower", "both", "--out", out_a, quiet=True)
    oa, _ = testlib.load_safetensors(out_a)
    _, cfg_a = testlib.config_of(out_a)
    ck.equal("HF .bin: heads from config.json", [cfg_a["text_heads"], cfg_a["vision_heads"]], [H, HV])
    ck.equal("HF .bin: same tensor names as the OpenAI conversion", sorted(oa), sorted(ob))
    ck.true("HF .bin: same values (q/k/v concatenated, projections transposed)",
            all(np.array_equal(oa[k], ob[k]) for k in ob))
    b = os.path.join(d, "hf-st")
    os.makedirs(b)
    testlib.save_safetensors(os.path.join(b, "model.safetensors"),
                             {k: v.half().numpy() if v.is_floating_point() else v.numpy() for k, v in hf.items()})
    hf_config(b, H, HV)
    hf_tokenizer_files(b, merges)
    out_b = os.path.join(d, "hf-st.safetensors")
    testlib.convert("clip", b, "--tower", "text", "--out", out_b, quiet=True)
    obb, _ = testlib.load_safetensors(out_b)
    ck.true("HF model.safetensors (F16): text tensors equal the OpenAI conversion",
            all(np.array_equal(obb[k], ob[k]) for k in obb))
    r = testlib.forward(args.bpc_forward, "clip-text", out_b, feed, d, "hf")
    ck.close("encode_text (HF conversion)", r["encode"], ref_text)
    if cases:
        ck.equal("tokenizer from HF merges.txt = fixture tokens77", r["prompt_tokens"],
                 np.array([c["tokens77"] for c in cases[:12]], np.int32))

    print("refusals")
    p = testlib.convert("clip", out_vis, "--tower", "text", expect=2, quiet=True)
    ck.true("a safetensors file is not a CLIP checkpoint", "convert.py: error" in p.stderr)
    vis_only = {k: v for k, v in net.state_dict().items() if k.startswith("visual.")}
    torch.save(vis_only, os.path.join(d, "visual.pt"))
    p = testlib.convert("clip", os.path.join(d, "visual.pt"), "--tower", "text", expect=2, quiet=True)
    ck.true("--tower text on a vision-only file refused", "no text tower" in p.stderr)
    hf_config(b, H, HV, act="gelu")
    p = testlib.convert("clip", b, "--tower", "text", "--out", os.path.join(d, "x.safetensors"), expect=2, quiet=True)
    ck.true("non-QuickGELU HF config refused", "QuickGELU" in p.stderr)
    hf_config(b, H, HV)
    with open(os.path.join(b, "vocab.json"), encoding="utf-8") as f:
        v = json.load(f)
    key = merges[5].replace(" ", "")
    v[key] = 7
    with open(os.path.join(b, "vocab.json"), "w", encoding="utf-8") as f:
        json.dump(v, f)
    p = testlib.convert("clip", b, "--tower", "text", "--out", os.path.join(d, "x.safetensors"), expect=2, quiet=True)
    ck.true("vocab.json inconsistent with merges.txt refused", "vocab.json" in p.stderr)
    p = testlib.convert("clip", pt, "--tower", "text", "--out", os.path.join(d, "x.safetensors"), expect=2, quiet=True)
    ck.true("text tower without merges refused with a hint", "--merges" in p.stderr)
    if not args.keep:
        import shutil
        shutil.rmtree(d)
    ck.finish()


if __name__ == "__main__":
    main()
