#!/usr/bin/python3
"""Train the demo models on procedural furniture (scripts/train/furniture.py).

  train.py inpaint --out DIR [--minutes 30] [--steps N] [--resume] [--device cpu|cuda] ...
      Inpaint-E (one model for chairs, tables and lamps) jointly with a small
      CLIP-architecture text tower whose BPE vocabulary is learned from the
      generator's prompt corpus. Objective (BlendedPC finetune.py): Point-E's
      eps-MSE + VB (learned range), cosine schedule, 1024 steps, distinct t per
      batch element; guidance = the source cloud with the edited part masked
      ((0,0,0) and RGB 255, as run_inference.py), x_start = the target; with probability 0.1
      per step a COPY batch (text "COPY", guidance = the cloud itself, unmasked);
      text dropout 0.5 (the CLIP vector zeroed, the guidance kept); Adam.
      --text-aux W adds W x an auxiliary cross-entropy on the text vectors (a
      linear head telling the prompts' (attribute, direction) classes apart,
      not exported) so the jointly trained tower cannot collapse; a resumed
      run may switch it on (RESUME_OVERRIDES). --small-t F draws the share F of
      every batch's t from [0, --small-t-max) (a fine-tuning stage for the
      sampler's last steps, which the sigma -> t truncation runs at t = 0).
      --kept-final W adds W x the error of the edit pass's output prediction on the
      kept points (t = 0, CFG 3, states as clean as the sampler's last step) on a
      side batch of --kept-final-n examples (its t spread over [0, --kept-final-tmax)):
      a training-only term, off by default. --kept-final-target uncond aims it at the
      unconditional branch's detached prediction (CFG's extrapolation alone).
  train.py seg --category chair --out DIR [--minutes 5] [--resume] ...
      The PointNet part segmenter of one category (fxia22 pointnet/model.py, utils/train_segmentation.py: NLL on
      log-softmax, Adam 1e-3), on the engine's input: the model's N FPS points in
      the ShapeTalk frame, mean-centred, unit max norm (BlendedPC segment_pointcloud).

Every run is deterministic for a seed: sample i of step s comes from
furniture.rng_for(seed, s * batch + i), the step's t / noise / dropout from
rng_for(seed, s, stream); so --resume continues exactly where the checkpoint
was taken. Checkpoints (DIR/ckpt.pt for inpaint, DIR/seg-<C>.pt for seg) are
written atomically every --ckpt-minutes and at the end; the loss log is
DIR/log.jsonl (DIR/seg-<C>-log.jsonl).

Use /usr/bin/python3 (Debian's python3-torch). --threads sets torch's intra-op
threads (default 1).
"""
import argparse
import copy
import json
import os
import signal
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import numpy as np  # noqa: E402
import torch  # noqa: E402

import bpe  # noqa: E402
import export as E  # noqa: E402
import furniture as F  # noqa: E402
import model as M  # noqa: E402

STREAM_PAIR, STREAM_STEP, STREAM_SEG = 1, 3, 5


def default_config():
    return dict(width=128, layers=4, heads=4, points=256, embed_dim=768,
                text_width=128, text_layers=3, text_heads=2, merges=4000,
                batch=16, lr=3e-4, warmup=200, grad_clip=1.0, ema=0.999,
                copy_prob=0.1, text_drop=0.5, seed=0, yaw="quarter", zero_conv_init="identity",
                categories="chair,table,lamp", attributes="all", dense=2048, text_aux=0.0, compute="fp32",
                small_t=0.0, small_t_max=16, kept_final=0.0, kept_final_n=4, kept_final_tmax=1,
                kept_final_target="truth", zero_conv_tie="none")


# Config values a resumed run may change (the rest define the model or the data stream).
# "attributes" changes which edits the stream draws from the step it is changed at (a
# fine-tuning stage); the resumed run is still deterministic for its recorded "changes".
# "small_t" (a fraction of each batch) draws that share of the batch's t from [0, small_t_max)
# instead of [0, 1024): the sampler's sigma -> t truncation (k_diffusion.py GaussianToKarrasDenoiser) evaluates the last 6
# of its 64 steps at t = 0 and 9 at t < 8, where uniform t puts 0.8 % of the training. The last
# of them is the output's x0 prediction, which re-denoises the kept points under the edit's
# text and CFG (BlendedPC k_diffusion.py). Off (0) by default, which is upstream's objective.
# "kept_final" (a weight, 0 = off, upstream's objective) adds a term on a side batch of the first
# kept_final_n examples of every edit (non-COPY) step: the edit pass's output is its step-63 x0
# prediction (BlendedPC k_diffusion.py), at sigma-hat 1.05e-3, which the sigma -> t truncation runs at
# t = 0, under CFG 3 on x0, and for the kept points on the copy trajectory's state. The
# term is the squared error of exactly that guided prediction on the kept points (where the
# target is the guidance itself, furniture.training_example), in units of sigma(t=0), on states
# x0 + sigma eps with sigma log-uniform between sigma-hat_63 and sigma(t=0). Run in fp32 (bf16
# cannot resolve noise of that size on coordinates near 1), on the fp32 master networks, with
# the text vectors detached (the text tower is not pushed to give weaker prompts).
# kept_final_tmax > 1 spreads the side batch's t over [0, kept_final_tmax): t > 0 at its own sigma
# (the training distribution), so the t = 0 behaviour it teaches does not jump at t = 1, where the
# sampler's last steps cross from one to the other.
# kept_final_target "uncond" aims the term at the unconditional branch's own (detached) prediction
# instead of the target: the error is then CFG's extrapolation (scale - 1)(c - u) alone. At the
# eps-MSE optimum c = u on the kept points (the guidance gives them; the prompt tells nothing
# more about them), so this term asks for no accuracy the objective does not, only that the
# prompt leave the kept points' prediction alone.
KEPT_FINAL_TARGETS = ("truth", "uncond")
# "zero_conv_tie" "equivariant" keeps every zero_conv on the maps that treat the point tokens
# alike (model.tie_zero_conv: projected after every optimiser step, and once on the weights and
# the EMA when switched on). A constraint on the weights' values, not on the objective, which
# stays upstream's: the architecture and the exported files are upstream's (a full token-by-token
# conv); only the trained values have that form. "none", the default, trains it freely as upstream.
ZERO_CONV_TIES = ("none", "equivariant")
RESUME_OVERRIDES = ("lr", "text_aux", "grad_clip", "compute", "attributes", "small_t", "small_t_max",
                    "kept_final", "kept_final_n", "kept_final_tmax", "kept_final_target", "zero_conv_tie")
SIGMA_HAT_LAST = M.karras_sigmas(M.STEPS)[M.STEPS - 1] * (1.0 + M.churn_gamma(M.STEPS))  # the output's step

# Classes of the auxiliary text loss (text_aux > 0): what a prompt asks for, (attribute,
# direction) or COPY. A linear head on the text vector is trained to tell them apart, so the
# jointly trained text tower cannot collapse to one vector for every prompt (the first run's
# tower gave cosine 0.99 between "thinner seat" and "thicker seat"). Training only: the head
# is not exported, the engine runs the text tower alone.
def aux_classes():
    out = []
    for attr, (cat, part, key, how) in F.ATTRIBUTES.items():
        if how == "mul":
            dirs = [-1, 1]
        else:
            dirs = sorted({d for (k, d) in F.ADJECTIVES if k == key}, key=str)
        out += [(attr, str(d)) for d in dirs]
    return out + [("COPY", "")]


AUX_CLASSES = aux_classes()
AUX_INDEX = {c: i for i, c in enumerate(AUX_CLASSES)}


# ---------------------------------------------------------------------------------------------
# Batches

def to_pointe_raw(pts_shapetalk):
    """[N,3] ShapeTalk -> [6,N] raw encode() layout in the Point-E frame, RGB 0."""
    p = F.shapetalk_to_pointe(pts_shapetalk).astype(np.float32)
    out = np.zeros((6, len(p)), np.float32)
    out[:3] = p.T
    return out


def attribute_list(spec, cats):
    """--attributes: "all", or names of furniture.ATTRIBUTES separated by commas; "all" may
    appear among them and a name may repeat: each entry is drawn equally often, so a name
    listed k times is drawn k times as often (e.g. "all,seat_thickness,seat_thickness")."""
    out = []
    for name in spec.split(","):
        name = name.strip()
        if name == "all":
            out += list(F.ATTRIBUTES)
        elif name in F.ATTRIBUTES:
            out.append(name)
        else:
            raise SystemExit("--attributes: unknown attribute %r (expected \"all\" or one of %s)"
                             % (name, ", ".join(F.ATTRIBUTES)))
    out = [a for a in out if F.ATTRIBUTES[a][0] in cats]
    if not out:
        raise SystemExit("--attributes %r: no attribute left for categories %s" % (spec, ",".join(cats)))
    return out


class PairSource:
    """Deterministic edit pairs for training: index -> (source, target, mask, prompt, info)."""

    def __init__(self, cfg):
        self.cfg = cfg
        cats = cfg["categories"].split(",")
        self.attrs = attribute_list(cfg["attributes"], cats)

    def example(self, index):
        rng = F.rng_for(self.cfg["seed"], index, STREAM_PAIR)
        attr = self.attrs[int(rng.integers(0, len(self.attrs)))]
        pair = F.make_pair(rng, attribute=attr, n_dense=self.cfg["dense"], yaw=self.cfg["yaw"], with_target=False)
        src, tgt, mask = F.training_example(pair, self.cfg["points"], rng)
        return src, tgt, mask, pair["prompt"], pair


def make_batch(source, tok, step, cfg):
    """Everything one step needs, as numpy arrays (deterministic in (seed, step))."""
    B, N = cfg["batch"], cfg["points"]
    rs = F.rng_for(cfg["seed"], step, STREAM_STEP)
    copy = bool(rs.uniform() < cfg["copy_prob"])
    x0 = np.zeros((B, 6, N), np.float32)
    g = np.zeros((B, 6, N), np.float32)
    tokens = np.zeros((B, bpe.CONTEXT), np.int64)
    aux = np.zeros(B, np.int64)
    for b in range(B):
        src, tgt, mask, prompt, pair = source.example(step * B + b)
        aux[b] = AUX_INDEX[("COPY", "") if copy else (pair["attribute"], str(pair["direction"]))]
        gs = to_pointe_raw(src)
        if copy:  # BlendedPC finetune.py: texts = COPY, guidance = the shape itself, unmasked
            x0[b], g[b], prompt = gs, gs, F.COPY_PROMPT
        else:
            x0[b] = to_pointe_raw(tgt)
            gs[:3, mask] = 0.0
            gs[3:, mask] = 255.0
            g[b] = gs
        tokens[b] = tok.tokenize(prompt)
    t = rs.choice(1024, size=B, replace=False)  # distinct t per batch element (finetune.py)
    t = small_timesteps(t, rs, cfg)
    drop = rs.uniform(size=B) < cfg["text_drop"]
    noise = rs.standard_normal((B, 6, N)).astype(np.float32)
    out = dict(x0=x0, guidance=g, tokens=tokens, t=t, drop=drop, noise=noise, copy=copy, aux=aux)
    if cfg["kept_final"] > 0 and not copy:  # drawn last: the stream before is unchanged
        k = min(int(cfg["kept_final_n"]), B)
        out["kf_u"] = rs.uniform(size=k)
        out["kf_noise"] = rs.standard_normal((k, 6, N)).astype(np.float32)
        tmax = int(cfg["kept_final_tmax"])
        out["kf_t"] = rs.integers(0, tmax, size=k) if tmax > 1 else np.zeros(k, np.int64)
    return out


def small_timesteps(t, rs, cfg):
    """The first round(small_t x B) of the batch's t redrawn, distinct, from [0, small_t_max);
    the others, where they fall in that range, redrawn from above it, so all stay distinct.
    Draws nothing when small_t is 0 (the stream, and every batch, as before)."""
    k = int(round(cfg["small_t"] * len(t)))
    if k <= 0:
        return t
    lo = int(cfg["small_t_max"])
    if not (k <= lo < 1024 - len(t)):
        raise SystemExit("--small-t-max: between %d and %d for --small-t %g at batch %d, not %d"
                         % (k, 1024 - len(t) - 1, cfg["small_t"], len(t), lo))
    t = t.copy()
    t[:k] = rs.choice(lo, size=k, replace=False)
    rest = t[k:]
    clash = rest < lo
    if clash.any():
        pool = np.setdiff1d(np.arange(lo, 1024), rest)
        rest[clash] = rs.choice(pool, size=int(clash.sum()), replace=False)
    return t


def kept_final_loss(net, diff, x0, g, tv, bt, dev, target="truth"):
    """The kept_final term (see RESUME_OVERRIDES): the CFG-guided x0 prediction on the kept points
    of the side batch, against their target ("truth") or the unconditional branch's detached
    prediction ("uncond"), squared, in units of sigma(t); at t = 0 on states as clean as the
    sampler's last step, at t > 0 on the training distribution."""
    k = len(bt["kf_u"])
    t = torch.from_numpy(np.asarray(bt["kf_t"], np.int64)).to(dev)
    ac = diff.np["ac"][bt["kf_t"]]
    s_t = np.sqrt(1.0 / ac - 1.0)  # sigma of each t
    lo, hi = np.log(SIGMA_HAT_LAST), np.log(s_t)
    sig_np = np.where(bt["kf_t"] == 0, np.exp(lo + bt["kf_u"] * (hi - lo)), s_t)
    sig = torch.from_numpy(sig_np.astype(np.float32)).to(dev)[:, None, None]
    x = x0[:k] + sig * torch.from_numpy(bt["kf_noise"]).to(dev)  # Karras state x0 + sigma eps
    xv = x / torch.sqrt(sig * sig + 1.0)  # c_in (GaussianToKarrasDenoiser); at t > 0 this is q_sample
    xv2, t2 = torch.cat([xv, xv]), torch.cat([t, t])
    out = net(xv2, t2, torch.cat([tv[:k], torch.zeros_like(tv[:k])]), torch.cat([g[:k], g[:k]]))
    x0p = diff.x0_from_eps(xv2, t2, out[:, :6]).clamp(-1, 1)
    c, u = x0p[:k], x0p[k:]
    if target == "uncond":
        u = u.detach()
    guided = M.cfg_x0(c, u, M.GUIDANCE_SCALE)
    want = u if target == "uncond" else x0[:k]
    kept = (g[:k, 3] < 127.5).float()  # raw guidance: kept points RGB 0, the masked part 255
    unit = torch.from_numpy(s_t.astype(np.float32)).to(dev)[:, None]
    err = (((guided[:, :3] - want[:, :3]) ** 2).sum(dim=1)) / (unit * unit)
    return (err * kept).sum() / (3.0 * kept.sum()).clamp(min=1.0)


_W = {}


def _worker_init(cfg, merges):
    torch.set_num_threads(1)
    _W["cfg"], _W["tok"], _W["src"] = cfg, bpe.Tokenizer(merges), PairSource(cfg)


def _worker_batch(step):
    return make_batch(_W["src"], _W["tok"], step, _W["cfg"])


class Batches:
    """make_batch(step) in this process, or prefetched by `workers` processes (a bounded queue of
    the next steps; the batches are the same either way)."""

    def __init__(self, cfg, merges, source, tok, workers, depth=4):
        self.cfg, self.source, self.tok = cfg, source, tok
        self.pool, self.pending = None, {}
        self.depth = depth * max(1, workers)
        if workers > 0:
            import multiprocessing as mp
            self.pool = mp.get_context("fork").Pool(workers, _worker_init, (cfg, merges))

    def get(self, step):
        if self.pool is None:
            return make_batch(self.source, self.tok, step, self.cfg)
        for s in range(step, step + self.depth):
            if s not in self.pending:
                self.pending[s] = self.pool.apply_async(_worker_batch, (s,))
        return self.pending.pop(step).get()

    def close(self):
        if self.pool is not None:
            self.pool.terminate()


def scaled(x_raw):
    """scale_channels on numpy [B,6,N]: coords x2, RGB x 2/255 - 1 (point_e/diffusion/sampler.py)."""
    s = x_raw.copy()
    s[:, :3] *= 2.0
    s[:, 3:] = s[:, 3:] * (2.0 / 255.0) - 1.0
    return s


# ---------------------------------------------------------------------------------------------
# Checkpoints and logs

class StopRequest:
    """When a training loop ends: at --steps, after --minutes of this session, or on SIGINT /
    SIGTERM after the current step, which then writes its final checkpoint (an interrupted
    run loses nothing it has done)."""

    def __init__(self, a):
        self.signal = None
        self.max_steps, self.seconds = a.steps, a.minutes * 60
        self.t_session = time.time()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handler)

    def now(self, step):
        return bool((self.max_steps and step >= self.max_steps)
                    or (self.seconds and time.time() - self.t_session >= self.seconds)
                    or self.signal is not None)

    def _handler(self, signum, frame):
        if self.signal is not None:  # a second signal: stop at once
            raise KeyboardInterrupt
        self.signal = signum
        print("signal %d: stopping after this step" % signum, flush=True)


class RunClock:
    """A run's training time across sessions: the seconds trained before this process plus this
    process's; due() is true once every --ckpt-minutes (the periodic checkpoint)."""

    def __init__(self, seconds, ckpt_minutes):
        self.before, self.t0 = seconds, time.time()
        self.every, self.t_ckpt = ckpt_minutes * 60, self.t0

    def seconds(self):
        return self.before + time.time() - self.t0

    def due(self):
        now = time.time()
        if now - self.t_ckpt < self.every:
            return False
        self.t_ckpt = now
        return True


def save_atomic(obj, path):
    tmp = path + ".tmp-%d" % os.getpid()
    torch.save(obj, tmp)
    if os.path.exists(path):
        os.replace(path, path[:-3] + "-prev.pt")
    os.replace(tmp, path)


class Ema:
    def __init__(self, modules, decay):
        self.decay = decay
        self.shadow = [{k: v.detach().clone() for k, v in m.state_dict().items()} for m in modules]

    @torch.no_grad()
    def update(self, modules, step):
        d = min(self.decay, (1 + step) / (10 + step))
        for sh, m in zip(self.shadow, modules):
            for k, v in m.state_dict().items():
                if v.dtype.is_floating_point:
                    sh[k].mul_(d).add_(v.detach(), alpha=1 - d)
                else:
                    sh[k].copy_(v)


def lr_at(step, cfg):
    start = cfg["init"]["step"] if cfg.get("init") else 0  # --init: a fresh optimiser warms up again
    return cfg["lr"] * min(1.0, (step - start + 1) / max(1, cfg["warmup"]))


# --init MODELS_DIR: a new run that starts from exported weight files (export.py) instead of
# random weights, e.g. the bundled data/models/ of an earlier session whose run folder is gone.
# The files define the networks, the BPE merges and the step count, and give the training options
# their run used (export.py's train_config; a flag overrides one). The model and its EMA both
# start from the exported (EMA, F16) weights, with a fresh optimiser, which warms up again.
INIT_KEYS = {"width": "width", "layers": "layers", "heads": "heads", "points": "n_points", "embed_dim": "clip_dim"}
INIT_TEXT_KEYS = {"text_width": "width", "text_layers": "layers", "text_heads": "heads"}


def refuse_init_over(state, a, ck_path):
    if state:
        raise SystemExit("--init %s: %s has a checkpoint, which --resume continues; --init starts a new run "
                         "(another --out)" % (a.init, ck_path))


def init_from_export(models_dir, cfg, a):
    """dict(net, clip, merges, step, seconds) of --init MODELS_DIR; cfg gets the files' network sizes.
    A flag that contradicts the files is refused."""
    path = os.path.join(models_dir, "inpaint-e-chair.safetensors")
    for p in (path, os.path.join(models_dir, "clip-vit-l14-text.safetensors")):
        if not os.path.isfile(p):
            raise SystemExit("--init %s: no %s (a folder written by export.py)" % (models_dir, os.path.basename(p)))
    _, kind, icfg = E.read(path)
    ct, ckind, ccfg = E.read(os.path.join(models_dir, "clip-vit-l14-text.safetensors"))
    if kind != "inpaint-e" or ckind != "clip-text" or "trained_steps" not in icfg:
        raise SystemExit("--init %s: not an export of scripts/train (kinds %s / %s, no trained_steps)"
                         % (models_dir, kind, ckind))
    for k, v in icfg.get("train_config", {}).items():  # the run's training options, unless a flag says
        if k in cfg and getattr(a, k, None) is None:
            cfg[k] = v
    for keys, fc in ((INIT_KEYS, icfg), (INIT_TEXT_KEYS, ccfg)):
        for k, fk in keys.items():
            v = getattr(a, k, None)
            if v is not None and v != fc[fk]:
                raise SystemExit("--init %s: --%s %s contradicts the files' %s" % (models_dir, k.replace("_", "-"), v, fc[fk]))
            cfg[k] = fc[fk]
    if ccfg["embed_dim"] != cfg["embed_dim"]:
        raise SystemExit("--init %s: text tower embed_dim %d, Inpaint-E clip_dim %d" % (models_dir, ccfg["embed_dim"], cfg["embed_dim"]))
    net, clip, _, _ = E.load_exported(models_dir, "chair")
    step = int(icfg["trained_steps"])
    cfg["init"] = dict(models=os.path.abspath(models_dir), step=step)
    return dict(net=net, clip=clip, merges=bytes(ct["bpe_merges"]).decode("utf-8"), step=step,
                seconds=float(icfg["trained_minutes"]) * 60)


# ---------------------------------------------------------------------------------------------
# Inpaint-E + text tower

def train_inpaint(a):
    out = a.out
    os.makedirs(out, exist_ok=True)
    ck_path = os.path.join(out, "ckpt.pt")
    dev = torch.device(a.device)
    state = None
    if a.resume and os.path.exists(ck_path):
        state = torch.load(ck_path, map_location="cpu")
        cfg = dict(default_config(), **state["config"])  # keys added since the run began: their defaults
        print("resuming %s at step %d (%.1f min trained)" % (ck_path, state["step"], state["seconds"] / 60))
        for k in RESUME_OVERRIDES:
            v = getattr(a, k, None)
            if v is not None and v != cfg[k]:
                print("  %s: %s -> %s from step %d" % (k, cfg[k], v, state["step"]))
                cfg.setdefault("changes", []).append(dict(step=state["step"], key=k, old=cfg[k], new=v))
                cfg[k] = v
    else:
        if a.resume:
            print("no checkpoint at %s: starting fresh" % ck_path)
        cfg = default_config()
        for k in cfg:
            v = getattr(a, k, None)
            if v is not None:
                cfg[k] = v
    init = None
    if a.init:
        refuse_init_over(state, a, ck_path)
        init = init_from_export(a.init, cfg, a)
    merges = state["merges"] if state else init["merges"] if init else bpe.learn_merges(F.prompt_corpus(), cfg["merges"])
    tok = bpe.Tokenizer(merges)
    torch.manual_seed(cfg["seed"])
    net, clip = M.build_models(cfg, tok.vocab_size)
    if init:
        net.load_state_dict(init["net"].state_dict())
        clip.load_state_dict(init["clip"].state_dict())
        print("starting from %s at step %d (%.1f min trained)" % (a.init, init["step"], init["seconds"] / 60))
    net.to(dev)
    clip.to(dev)
    params = list(net.parameters()) + list(clip.parameters())
    opt = torch.optim.Adam(params, lr=cfg["lr"])
    aux = torch.nn.Linear(cfg["embed_dim"], len(AUX_CLASSES)).to(dev) if cfg["text_aux"] > 0 or (
        state and state.get("aux")) else None
    ema = Ema([net, clip], cfg["ema"]) if cfg["ema"] > 0 else None
    step, seconds = (init["step"], init["seconds"]) if init else (0, 0.0)
    # The aux head is the optimizer's second parameter group. A checkpoint from
    # before the head existed has one group; the head's is added after loading it.
    saved_aux_group = bool(state) and len(state["optimizer"]["param_groups"]) == 2
    if aux is not None and (saved_aux_group or not state):
        opt.add_param_group({"params": list(aux.parameters())})
    if state:
        net.load_state_dict(state["model"])
        clip.load_state_dict(state["text"])
        if aux is not None and state.get("aux"):
            aux.load_state_dict(state["aux"])
        opt.load_state_dict(state["optimizer"])
        if aux is not None and not saved_aux_group:
            opt.add_param_group({"params": list(aux.parameters())})
        if ema and state.get("ema"):
            ema.shadow = state["ema"]
        step, seconds = state["step"], state["seconds"]
    if ema:
        ema.shadow = [{k: v.to(dev) for k, v in sh.items()} for sh in ema.shadow]
    # compute "bf16": forward and backward run on bfloat16 copies of the two networks (AVX512-BF16
    # products; about 2x faster than fp32 on this CPU, and torch 1.13's CPU autocast cannot run
    # these models). The fp32 weights stay the master copy: Adam, the EMA, the checkpoints and the
    # export see only them; the copies are refreshed from them before every step, their gradients
    # handed back in fp32, and the losses computed in fp32 from the bf16 outputs.
    if cfg["compute"] not in ("fp32", "bf16"):
        raise SystemExit("--compute: fp32 or bf16, not %r" % cfg["compute"])
    if not 0.0 <= cfg["small_t"] <= 1.0:
        raise SystemExit("--small-t: a fraction of the batch in [0, 1], not %g" % cfg["small_t"])
    small_timesteps(np.arange(cfg["batch"]), np.random.default_rng(0), cfg)  # refuses a bad --small-t-max now
    if cfg["kept_final"] < 0 or cfg["kept_final_n"] < 1 or not 1 <= cfg["kept_final_tmax"] <= 1024:
        raise SystemExit("--kept-final: a weight >= 0, --kept-final-n: at least 1 and --kept-final-tmax: "
                         "1 to 1024, not %g, %d and %d" % (cfg["kept_final"], cfg["kept_final_n"], cfg["kept_final_tmax"]))
    if cfg["kept_final_target"] not in KEPT_FINAL_TARGETS:
        raise SystemExit("--kept-final-target: one of %s, not %r" % (", ".join(KEPT_FINAL_TARGETS), cfg["kept_final_target"]))
    if cfg["zero_conv_tie"] not in ZERO_CONV_TIES:
        raise SystemExit("--zero-conv-tie: one of %s, not %r" % (", ".join(ZERO_CONV_TIES), cfg["zero_conv_tie"]))
    tie = cfg["zero_conv_tie"] == "equivariant"
    if tie:  # a no-op on weights that have the form already (a run that had it from its start)
        M.tie_zero_convs(net)
        if ema:
            M.tie_zero_convs(ema.shadow[0])
    if cfg["compute"] == "bf16":
        net_c, clip_c = copy.deepcopy(net).bfloat16(), copy.deepcopy(clip).bfloat16()
        pairs = list(zip(list(net_c.parameters()) + list(clip_c.parameters()), params))
        cdt = torch.bfloat16
    else:
        net_c, clip_c, pairs, cdt = net, clip, [], torch.float32
    diff = M.Diffusion(1024)
    source = PairSource(cfg)
    n_params = sum(p.numel() for p in net.parameters())
    n_text = sum(p.numel() for p in clip.parameters())
    with open(os.path.join(out, "config.json"), "w") as f:
        json.dump(dict(cfg, inpaint_params=n_params, text_params=n_text, vocab=tok.vocab_size,
                       merges_count=len(tok.merges)), f, indent=1)
    print("Inpaint-E %s params, text tower %s params (vocab %d), device %s, %d thread(s)"
          % (format(n_params, ","), format(n_text, ","), tok.vocab_size, dev, torch.get_num_threads()))

    def checkpoint():
        save_atomic(dict(config=cfg, merges=merges, step=step, seconds=clock.seconds(), model=net.state_dict(),
                         text=clip.state_dict(), optimizer=opt.state_dict(),
                         aux=aux.state_dict() if aux is not None else None,
                         ema=[{k: v.cpu() for k, v in sh.items()} for sh in ema.shadow] if ema else None),
                    ck_path)
        print("checkpoint %s at step %d" % (ck_path, step), flush=True)

    batches = Batches(cfg, merges, source, tok, a.workers)
    log = open(os.path.join(out, "log.jsonl"), "a")
    stop = StopRequest(a)
    clock = RunClock(seconds, a.ckpt_minutes)
    acc = dict(loss=0.0, mse=0.0, vb=0.0, aux=0.0, kf=0.0, n=0, copy=0, data=0.0, t0=time.time())
    for m in (net, clip, net_c, clip_c):
        m.train()
    while not stop.now(step):
        td = time.time()
        bt = batches.get(step)
        acc["data"] += time.time() - td
        x0 = torch.from_numpy(scaled(bt["x0"])).to(dev)
        g = torch.from_numpy(bt["guidance"]).to(dev)
        tokens = torch.from_numpy(bt["tokens"]).to(dev)
        t = torch.from_numpy(bt["t"]).long().to(dev)
        noise = torch.from_numpy(bt["noise"]).to(dev)
        keep = torch.from_numpy(~bt["drop"]).float().to(dev)[:, None]
        if pairs:
            with torch.no_grad():
                for pc, p in pairs:
                    pc.copy_(p)
        tv = M.text_vectors(clip_c, tokens)
        emb = tv * keep.to(cdt)  # text dropout: the CLIP vector zeroed (finetune.py)
        x_t = diff.q_sample(x0, t, noise)
        outp = net_c(x_t.to(cdt), t, emb, g.to(cdt)).float()
        mse, vb = diff.training_losses(outp, x0, x_t, t, noise)
        loss = (mse + vb).mean()
        kf_loss = torch.zeros(())
        if "kf_u" in bt:
            kf_loss = kept_final_loss(net, diff, x0, g, tv.detach().float(), bt, dev, cfg["kept_final_target"])
            loss = loss + cfg["kept_final"] * kf_loss
        aux_loss = torch.zeros(())
        if aux is not None and cfg["text_aux"] > 0:  # on every prompt, dropped or not
            aux_loss = torch.nn.functional.cross_entropy(aux(tv.float()), torch.from_numpy(bt["aux"]).to(dev))
            loss = loss + cfg["text_aux"] * aux_loss
        for grp in opt.param_groups:
            grp["lr"] = lr_at(step, cfg)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        for pc, p in pairs:  # the bf16 copies' gradients, added to what the fp32 terms gave
            if pc.grad is not None:
                p.grad = pc.grad.float() if p.grad is None else p.grad + pc.grad.float()
            pc.grad = None
        if cfg["grad_clip"] > 0:
            if aux is None:
                torch.nn.utils.clip_grad_norm_(params, cfg["grad_clip"])
            else:  # the text loss's gradients must not scale Inpaint-E's down: clipped apart
                torch.nn.utils.clip_grad_norm_(list(net.parameters()), cfg["grad_clip"])
                torch.nn.utils.clip_grad_norm_(list(clip.parameters()) + list(aux.parameters()), cfg["grad_clip"])
        opt.step()
        if tie:
            M.tie_zero_convs(net)
        if ema:
            ema.update([net, clip], step)
        step += 1
        acc["loss"] += float(loss)
        acc["mse"] += float(mse.mean())
        acc["vb"] += float(vb.mean())
        acc["aux"] += float(aux_loss)
        acc["kf"] += float(kf_loss)
        acc["n"] += 1
        acc["copy"] += int(bt["copy"])
        if step % a.log_every == 0 or step == 1:
            now = time.time()
            n = acc["n"]
            rec = dict(step=step, loss=acc["loss"] / n, mse=acc["mse"] / n, vb=acc["vb"] / n, text_aux=acc["aux"] / n,
                       kept_final=acc["kf"] / max(1, n - acc["copy"]),
                       copy_steps=acc["copy"], lr=lr_at(step - 1, cfg), sec_per_step=(now - acc["t0"]) / n,
                       data_sec_per_step=acc["data"] / n, minutes=clock.seconds() / 60)
            log.write(json.dumps(rec) + "\n")
            log.flush()
            print("step %6d  loss %.4f  mse %.4f  vb %.4f  text-aux %.3f  kept-final %.3f  %.3f s/step (data %.3f)"
                  "  %.1f min"
                  % (step, rec["loss"], rec["mse"], rec["vb"], rec["text_aux"], rec["kept_final"], rec["sec_per_step"],
                     rec["data_sec_per_step"], rec["minutes"]), flush=True)
            acc = dict(loss=0.0, mse=0.0, vb=0.0, aux=0.0, kf=0.0, n=0, copy=0, data=0.0, t0=now)
        if clock.due():
            checkpoint()
    checkpoint()
    batches.close()
    log.close()
    return 0


# ---------------------------------------------------------------------------------------------
# PointNet segmenter

def seg_batch(cfg, category, step):
    B = cfg["batch"]
    rs = F.rng_for(cfg["seed"], step, STREAM_SEG + 100)
    sizes = [cfg["points"], cfg["points"], cfg["points"], 2 * cfg["points"], 4 * cfg["points"]]
    n = sizes[int(rs.integers(0, len(sizes)))]
    X = np.zeros((B, 3, n), np.float32)
    Y = np.zeros((B, n), np.int64)
    for b in range(B):
        rng = F.rng_for(cfg["seed"], step * B + b, STREAM_SEG + 1 + F.CATEGORIES.index(category))
        pts, lab, _ = F.sample_shape(rng, category, cfg["dense"], cfg["yaw"])
        idx = F.fps(pts, n, int(rng.integers(0, len(pts))))
        p = pts[idx] + rng.normal(0, cfg["jitter"], size=(len(idx), 3))
        X[b] = M.segmenter_input(p).T
        Y[b] = lab[idx]
    return X, Y


def train_seg(a):
    cat = a.category
    os.makedirs(a.out, exist_ok=True)
    ck_path = os.path.join(a.out, "seg-%s.pt" % cat)
    dev = torch.device(a.device)
    state = torch.load(ck_path, map_location="cpu") if a.resume and os.path.exists(ck_path) else None
    cfg = state["config"] if state else dict(batch=a.batch or 16, lr=a.lr or 1e-3, points=a.points or 256,
                                             seed=a.seed if a.seed is not None else 0, dense=a.dense or 2048,
                                             yaw=a.yaw or "quarter", jitter=0.004, category=cat)
    torch.manual_seed(cfg["seed"])
    k = len(F.PARTS[cat])
    net = M.PointNetSeg(k).to(dev)
    opt = torch.optim.Adam(net.parameters(), lr=cfg["lr"], betas=(0.9, 0.999))
    step, seconds = 0, 0.0
    if a.init:
        refuse_init_over(state, a, ck_path)
    if state:
        net.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        step, seconds = state["step"], state["seconds"]
        print("resuming %s at step %d" % (ck_path, step))
    elif a.init:  # a new run from an exported segmenter (see init_from_export); fresh optimiser
        sp = os.path.join(a.init, "pointnet-seg-%s.safetensors" % cat)
        if not os.path.isfile(sp):
            raise SystemExit("--init %s: no %s (a folder written by export.py)" % (a.init, os.path.basename(sp)))
        t, kind, scfg = E.read(sp)
        if kind != "pointnet-seg" or scfg.get("parts") != F.PARTS[cat] or "trained_steps" not in scfg:
            raise SystemExit("--init %s: %s is not a %s segmenter of scripts/train (kind %s, parts %s)"
                             % (a.init, os.path.basename(sp), cat, kind, scfg.get("parts")))
        E.load_into(net, t)
        net.train()
        step = int(scfg["trained_steps"])
        cfg["init"] = dict(models=os.path.abspath(a.init), step=step)
        print("starting from %s at step %d" % (sp, step))
    log = open(os.path.join(a.out, "seg-%s-log.jsonl" % cat), "a")
    stop = StopRequest(a)
    clock = RunClock(seconds, a.ckpt_minutes)

    def checkpoint():
        save_atomic(dict(config=cfg, step=step, seconds=clock.seconds(), model=net.state_dict(),
                         optimizer=opt.state_dict(), parts=F.PARTS[cat]), ck_path)
        print("checkpoint %s at step %d" % (ck_path, step), flush=True)

    net.train()
    acc_l, acc_a, acc_n, t0 = 0.0, 0.0, 0, time.time()
    while not stop.now(step):
        X, Y = seg_batch(cfg, cat, step)
        X, Y = torch.from_numpy(X).to(dev), torch.from_numpy(Y).to(dev)
        for grp in opt.param_groups:  # StepLR-like halving every 2000 steps
            grp["lr"] = cfg["lr"] * 0.5 ** (step // 2000)
        logp, _ = net(X)
        loss = torch.nn.functional.nll_loss(logp.reshape(-1, k), Y.reshape(-1))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        step += 1
        acc_l += float(loss)
        acc_a += float((logp.argmax(-1) == Y).float().mean())
        acc_n += 1
        if step % a.log_every == 0 or step == 1:
            now = time.time()
            rec = dict(step=step, loss=acc_l / acc_n, acc=acc_a / acc_n, sec_per_step=(now - t0) / acc_n,
                       minutes=clock.seconds() / 60)
            log.write(json.dumps(rec) + "\n")
            log.flush()
            print("%s step %5d  nll %.4f  acc %.3f  %.3f s/step" % (cat, step, rec["loss"], rec["acc"],
                                                                   rec["sec_per_step"]), flush=True)
            acc_l, acc_a, acc_n, t0 = 0.0, 0.0, 0, now
        if clock.due():
            checkpoint()
    checkpoint()
    log.close()
    return 0


# ---------------------------------------------------------------------------------------------
# Point-E upsampler (the base model's N points -> the rest of a dense cloud)

STREAM_UP, STREAM_CLS, STREAM_SDF = 7, 9, 11


def upsample_defaults():
    return dict(width=128, layers=4, heads=4, cond_points=256, n_points=768, grid_tokens=256, grid_dim=1024,
                batch=8, lr=3e-4, warmup=100, grad_clip=1.0, ema=0.999, seed=0, yaw="quarter", jitter=0.0,
                compute="fp32", categories="chair,table,lamp")


def upsample_example(cfg, index, stream=STREAM_UP):
    """(low_res [6,M], rest [6,N]) raw Point-E frame, RGB 0: a (M + N)-point surface sample of a
    procedural shape, its M FPS points as the condition and the other N as the target (Point-E's
    upsampler data: the low-res cloud and the rest of the same dense sample)."""
    cats = cfg["categories"].split(",")
    rng = F.rng_for(cfg["seed"], index, stream)
    m, n = cfg["cond_points"], cfg["n_points"]
    pts, _, _ = F.sample_shape(rng, cats[int(rng.integers(0, len(cats)))], m + n, cfg["yaw"])
    idx = F.fps(pts, m, int(rng.integers(0, len(pts))))
    rest = np.setdiff1d(np.arange(len(pts)), idx)
    rest = rest[rng.permutation(len(rest))]
    low = pts[idx]
    if cfg["jitter"] > 0:
        low = low + rng.normal(0, cfg["jitter"], size=low.shape).astype(np.float32)
    return to_pointe_raw(low), to_pointe_raw(pts[rest])


def upsample_batch(cfg, step):
    B = cfg["batch"]
    low = np.zeros((B, 6, cfg["cond_points"]), np.float32)
    x0 = np.zeros((B, 6, cfg["n_points"]), np.float32)
    for b in range(B):
        low[b], x0[b] = upsample_example(cfg, step * B + b)
    rs = F.rng_for(cfg["seed"], step, STREAM_UP + 100)
    t = rs.choice(1024, size=B, replace=False)
    noise = rs.standard_normal(x0.shape).astype(np.float32)
    return low, x0, t, noise


def run_config(a, defaults, state):
    """The run's config: the checkpoint's (a resumed run), else the defaults with the flags."""
    if state:
        return state["config"]
    cfg = dict(defaults)
    for k in cfg:
        v = getattr(a, k, None)
        if v is not None:
            cfg[k] = v
    return cfg


def train_upsample(a):
    """The upsampler: Point-E's objective (eps-MSE + VB with learned range, A.8's loss) on the
    LINEAR schedule the engine samples it with (point_e/diffusion/configs.py, gaussian_diffusion.py get_named_beta_schedule)."""
    os.makedirs(a.out, exist_ok=True)
    ck_path = os.path.join(a.out, "upsample.pt")
    state = torch.load(ck_path, map_location="cpu") if a.resume and os.path.exists(ck_path) else None
    cfg = run_config(a, upsample_defaults(), state)
    if cfg["compute"] not in ("fp32", "bf16"):
        raise SystemExit("--compute: fp32 or bf16, not %r" % cfg["compute"])
    torch.manual_seed(cfg["seed"])
    net = M.Upsampler(cfg["width"], cfg["layers"], cfg["heads"], cfg["n_points"], cfg["cond_points"],
                      cfg["grid_tokens"], cfg["grid_dim"])
    opt = torch.optim.Adam(net.parameters(), lr=cfg["lr"])
    ema = Ema([net], cfg["ema"])
    step, seconds = 0, 0.0
    if state:
        net.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        ema.shadow = state["ema"]
        step, seconds = state["step"], state["seconds"]
        print("resuming %s at step %d" % (ck_path, step))
    if cfg["compute"] == "bf16":  # as train_inpaint: bf16 copies compute, the fp32 weights are the master
        net_c = copy.deepcopy(net).bfloat16()
        pairs = list(zip(net_c.parameters(), net.parameters()))
        cdt = torch.bfloat16
    else:
        net_c, pairs, cdt = net, [], torch.float32
    diff = M.Diffusion(1024, "linear")
    print("upsampler %s params (%d cond -> %d new points), %d thread(s)"
          % (format(sum(p.numel() for p in net.parameters()), ","), cfg["cond_points"], cfg["n_points"],
             torch.get_num_threads()), flush=True)
    log = open(os.path.join(a.out, "upsample-log.jsonl"), "a")
    stop = StopRequest(a)
    clock = RunClock(seconds, a.ckpt_minutes)

    def checkpoint():
        save_atomic(dict(config=cfg, step=step, seconds=clock.seconds(), model=net.state_dict(),
                         optimizer=opt.state_dict(), ema=ema.shadow), ck_path)
        print("checkpoint %s at step %d" % (ck_path, step), flush=True)

    acc = dict(loss=0.0, mse=0.0, vb=0.0, n=0, t0=time.time())
    net.train()
    net_c.train()
    while not stop.now(step):
        low, x0, t, noise = upsample_batch(cfg, step)
        low, x0 = torch.from_numpy(low), torch.from_numpy(scaled(x0))
        t, noise = torch.from_numpy(t).long(), torch.from_numpy(noise)
        if pairs:
            with torch.no_grad():
                for pc, p in pairs:
                    pc.copy_(p)
        x_t = diff.q_sample(x0, t, noise)
        outp = net_c(x_t.to(cdt), t, low.to(cdt)).float()
        mse, vb = diff.training_losses(outp, x0, x_t, t, noise)
        loss = (mse + vb).mean()
        for grp in opt.param_groups:
            grp["lr"] = lr_at(step, cfg)
        opt.zero_grad(set_to_none=True)
        if pairs:
            for pc, _ in pairs:
                pc.grad = None
            loss.backward()
            for pc, p in pairs:
                p.grad = None if pc.grad is None else pc.grad.float()
        else:
            loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), cfg["grad_clip"])
        opt.step()
        ema.update([net], step)
        step += 1
        acc["loss"] += float(loss)
        acc["mse"] += float(mse.mean())
        acc["vb"] += float(vb.mean())
        acc["n"] += 1
        if step % a.log_every == 0 or step == 1:
            now = time.time()
            k = acc["n"]
            rec = dict(step=step, loss=acc["loss"] / k, mse=acc["mse"] / k, vb=acc["vb"] / k,
                       sec_per_step=(now - acc["t0"]) / k, minutes=clock.seconds() / 60)
            log.write(json.dumps(rec) + "\n")
            log.flush()
            print("upsample step %6d  loss %.4f  mse %.4f  vb %.4f  %.2f s/step  %.1f min"
                  % (step, rec["loss"], rec["mse"], rec["vb"], rec["sec_per_step"], rec["minutes"]), flush=True)
            acc = dict(loss=0.0, mse=0.0, vb=0.0, n=0, t0=now)
        if clock.due():
            checkpoint()
    checkpoint()
    log.close()
    return 0


def cls_defaults():
    return dict(batch=16, lr=1e-3, seed=0, yaw="quarter", jitter=0.004, categories="chair,table,lamp",
                cls_points="256,512,1024")


def sdf_defaults():
    return dict(width=64, encoder_layers=2, encoder_heads=4, decoder_layers=2, decoder_heads=4, n_ctx=1024,
                batch=4, lr=3e-4, warmup=100, grad_clip=1.0, ema=0.999, seed=0, yaw="quarter", sdf_queries=1024,
                sdf_clamp=0.15, jitter=0.003, categories="chair,table,lamp")


def cls_batch(cfg, step, stream=STREAM_CLS):
    """A batch of procedural shapes of every category (labels = index in cfg categories), each an
    FPS of a fresh surface sample to one of the cls_points sizes (per batch), small jitter, then
    center_in_unit_sphere (ShapeTalk frame, Y up)."""
    cats = cfg["categories"].split(",")
    sizes = [int(v) for v in str(cfg["cls_points"]).split(",")]
    B = cfg["batch"]
    rs = F.rng_for(cfg["seed"], step, stream + 100)
    n = sizes[int(rs.integers(0, len(sizes)))]
    X = np.zeros((B, 3, n), np.float32)
    Y = np.zeros(B, np.int64)
    for b in range(B):
        rng = F.rng_for(cfg["seed"], step * B + b, stream)
        c = int(rng.integers(0, len(cats)))
        pts, _, _ = F.sample_shape(rng, cats[c], max(2048, n), cfg["yaw"])
        p = pts[F.fps(pts, n, int(rng.integers(0, len(pts))))] if n < len(pts) else pts
        p = p + rng.normal(0, cfg["jitter"], size=p.shape)
        X[b] = M.center_in_unit_sphere(p).T
        Y[b] = c
    return X, Y


def train_cls(a):
    """The PointNet shape classifier over the procedural categories (cross-entropy, Adam)."""
    os.makedirs(a.out, exist_ok=True)
    ck_path = os.path.join(a.out, "cls.pt")
    state = torch.load(ck_path, map_location="cpu") if a.resume and os.path.exists(ck_path) else None
    cfg = run_config(a, cls_defaults(), state)
    cats = cfg["categories"].split(",")
    torch.manual_seed(cfg["seed"])
    net = M.PointNetCls(len(cats))
    opt = torch.optim.Adam(net.parameters(), lr=cfg["lr"])
    step, seconds = 0, 0.0
    if state:
        net.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        step, seconds = state["step"], state["seconds"]
        print("resuming %s at step %d" % (ck_path, step))
    log = open(os.path.join(a.out, "cls-log.jsonl"), "a")
    stop = StopRequest(a)
    clock = RunClock(seconds, a.ckpt_minutes)

    def checkpoint():
        save_atomic(dict(config=cfg, step=step, seconds=clock.seconds(), model=net.state_dict(),
                         optimizer=opt.state_dict(), classes=cats), ck_path)
        print("checkpoint %s at step %d" % (ck_path, step), flush=True)

    net.train()
    acc_l, acc_a, acc_n, t0 = 0.0, 0.0, 0, time.time()
    while not stop.now(step):
        X, Y = cls_batch(cfg, step)
        X, Y = torch.from_numpy(X), torch.from_numpy(Y)
        for grp in opt.param_groups:
            grp["lr"] = cfg["lr"] * 0.5 ** (step // 500)
        logits = net(X)
        loss = torch.nn.functional.cross_entropy(logits, Y)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        step += 1
        acc_l += float(loss)
        acc_a += float((logits.argmax(-1) == Y).float().mean())
        acc_n += 1
        if step % a.log_every == 0 or step == 1:
            now = time.time()
            rec = dict(step=step, loss=acc_l / acc_n, acc=acc_a / acc_n, sec_per_step=(now - t0) / acc_n,
                       minutes=clock.seconds() / 60)
            log.write(json.dumps(rec) + "\n")
            log.flush()
            print("cls step %5d  ce %.4f  acc %.3f  %.3f s/step" % (step, rec["loss"], rec["acc"], rec["sec_per_step"]),
                  flush=True)
            acc_l, acc_a, acc_n, t0 = 0.0, 0.0, 0, now
        if clock.due():
            checkpoint()
    if a.bn_recalibrate:
        recalibrate_bn(net, [cls_batch(cfg, i, STREAM_CLS + 50)[0] for i in range(a.bn_recalibrate)])
        print("BatchNorm statistics recalibrated on %d batches" % a.bn_recalibrate, flush=True)
    checkpoint()
    log.close()
    return 0


@torch.no_grad()
def recalibrate_bn(net, batches):
    """Every BatchNorm's running mean / variance replaced by the plain average over `batches`
    (train-mode forwards, no update of the weights). A short run's running statistics still
    carry the initial (0, 1) at momentum 0.1 (7 % after 25 steps), which in eval mode scales
    down features whose true variance is small."""
    bns = [m for m in net.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
    saved = [m.momentum for m in bns]
    for m in bns:
        m.reset_running_stats()
        m.momentum = None  # cumulative moving average
    net.train()
    for X in batches:
        net(torch.from_numpy(X))
    for m, mo in zip(bns, saved):
        m.momentum = mo


def sdf_example(cfg, index, stream=STREAM_SDF):
    """(cloud [3, n_ctx], queries [3, Q], sdf [Q]) in the raw Point-E frame: the cloud a surface
    sample (jittered a little: the upsampler's output is not on the surface exactly); the queries
    half near the surface (surface points + N(0, 0.005) or N(0, 0.03)) and half uniform in the
    marching-cubes cube (+-0.51, pc_to_mesh side_length 1.02); targets the exact signed distances
    (furniture.shape_sdf, negative inside)."""
    cats = cfg["categories"].split(",")
    rng = F.rng_for(cfg["seed"], index, stream)
    n, Q = cfg["n_ctx"], cfg["sdf_queries"]
    pts, _, _, sdf = F.sample_shape_sdf(rng, cats[int(rng.integers(0, len(cats)))], n + Q // 2, cfg["yaw"])
    cloud = pts[:n] + rng.normal(0, cfg["jitter"], size=(n, 3))
    near = pts[n:]
    h = len(near) // 2
    near = near + np.concatenate([rng.normal(0, 0.005, size=(h, 3)), rng.normal(0, 0.03, size=(len(near) - h, 3))])
    q = np.concatenate([near, rng.uniform(-0.51, 0.51, size=(Q - len(near), 3))])
    d = sdf(q)
    return (F.shapetalk_to_pointe(cloud).T.astype(np.float32), F.shapetalk_to_pointe(q).T.astype(np.float32),
            d.astype(np.float32))


def sdf_batch(cfg, step):
    ex = [sdf_example(cfg, step * cfg["batch"] + b) for b in range(cfg["batch"])]
    return tuple(np.stack([e[i] for e in ex]) for i in range(3))


def train_sdf(a):
    """The Point-E SDF model: MSE on the signed distance clamped to +-sdf_clamp, Adam, EMA."""
    os.makedirs(a.out, exist_ok=True)
    ck_path = os.path.join(a.out, "sdf.pt")
    state = torch.load(ck_path, map_location="cpu") if a.resume and os.path.exists(ck_path) else None
    cfg = run_config(a, sdf_defaults(), state)
    torch.manual_seed(cfg["seed"])
    net = M.sdf_from_config(cfg)
    opt = torch.optim.Adam(net.parameters(), lr=cfg["lr"])
    ema = Ema([net], cfg["ema"])
    step, seconds = 0, 0.0
    if state:
        net.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        ema.shadow = state["ema"]
        step, seconds = state["step"], state["seconds"]
        print("resuming %s at step %d" % (ck_path, step))
    print("sdf model %s params, %d thread(s)" % (format(sum(p.numel() for p in net.parameters()), ","),
                                                torch.get_num_threads()), flush=True)
    log = open(os.path.join(a.out, "sdf-log.jsonl"), "a")
    stop = StopRequest(a)
    clock = RunClock(seconds, a.ckpt_minutes)

    def checkpoint():
        save_atomic(dict(config=cfg, step=step, seconds=clock.seconds(), model=net.state_dict(),
                         optimizer=opt.state_dict(), ema=ema.shadow), ck_path)
        print("checkpoint %s at step %d" % (ck_path, step), flush=True)

    net.train()
    acc_l, acc_n, t0 = 0.0, 0, time.time()
    c = cfg["sdf_clamp"]
    while not stop.now(step):
        pc, q, d = (torch.from_numpy(v) for v in sdf_batch(cfg, step))
        pred = net(q, pc)
        loss = ((pred.clamp(-c, c) - d.clamp(-c, c)) ** 2).mean() / (c * c)
        for grp in opt.param_groups:
            grp["lr"] = lr_at(step, cfg)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), cfg["grad_clip"])
        opt.step()
        ema.update([net], step)
        step += 1
        acc_l += float(loss)
        acc_n += 1
        if step % a.log_every == 0 or step == 1:
            now = time.time()
            rec = dict(step=step, loss=acc_l / acc_n, sec_per_step=(now - t0) / acc_n, minutes=clock.seconds() / 60)
            log.write(json.dumps(rec) + "\n")
            log.flush()
            print("sdf step %5d  loss %.5f  %.3f s/step" % (step, rec["loss"], rec["sec_per_step"]), flush=True)
            acc_l, acc_n, t0 = 0.0, 0, now
        if clock.due():
            checkpoint()
    checkpoint()
    log.close()
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("task", choices=["inpaint", "seg", "upsample", "cls", "sdf"])
    ap.add_argument("--out", required=True, help="run folder (checkpoints, logs)")
    ap.add_argument("--minutes", type=float, default=0, help="stop after this many minutes (this session)")
    ap.add_argument("--steps", type=int, default=0, help="stop at this total step count")
    ap.add_argument("--resume", action="store_true", help="continue from the run folder's checkpoint")
    ap.add_argument("--init", metavar="MODELS_DIR",
                    help="a new run starting from exported weight files (export.py; e.g. data/models)")
    ap.add_argument("--ckpt-minutes", type=float, default=5.0)
    ap.add_argument("--log-every", type=int, default=10)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--workers", type=int, default=0,
                    help="inpaint: processes generating batches ahead (0 = in the training process); 1 on a "
                         "2-vCPU machine, more for GPUs")
    ap.add_argument("--category", default="chair", choices=F.CATEGORIES, help="seg: the category")
    ap.add_argument("--bn-recalibrate", type=int, default=0, metavar="B",
                    help="cls: at the end, BatchNorm statistics re-estimated on B batches (weights unchanged)")
    d = default_config()
    for k, v in list(upsample_defaults().items()) + list(cls_defaults().items()) + list(sdf_defaults().items()):
        d.setdefault(k, v)
    for k, v in d.items():  # every config value can be overridden on a fresh run
        ap.add_argument("--" + k.replace("_", "-"), type=type(v), default=None, help="default %s" % (v,))
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    if a.device.startswith("cuda") and not torch.cuda.is_available():
        raise SystemExit("--device %s: no CUDA device available" % a.device)
    if a.task == "upsample":
        return train_upsample(a)
    if a.task == "cls":
        return train_cls(a)
    if a.task == "sdf":
        return train_sdf(a)
    return train_inpaint(a) if a.task == "inpaint" else train_seg(a)


if __name__ == "__main__":
    sys.exit(main())
