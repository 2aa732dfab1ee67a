"""PyTorch networks, diffusion objective and sampler of the demo model.

The project's own code; only names, shapes and formulas
follow upstream so that the exported state_dicts load in the C++ engine:

  InpaintE       Point-E base40M-textvec trunk (point_e/models/transformer.py) with BlendedPC's
                 cross-entity control blocks (BlendedPC transformer.py): per-head fused
                 [q|k|v] attention, token-mixing zero_conv, one prepared
                 guidance tensor shared by every block.
  ClipText       CLIP's text tower (clip/model.py): causal pre-LN blocks with a
                 [q|k|v]-split in_proj, QuickGELU, ln_final, EOT pooling,
                 x @ text_projection (no transpose).
  PointNetSeg    fxia22 PointNetDenseCls(k, feature_transform=False) (pointnet/model.py).
  Diffusion      cosine schedule, 1024 steps (gaussian_diffusion.py); the training loss
                 of Point-E's GaussianDiffusion with mean_type epsilon,
                 model_var_type learned_range, loss_type mse (BlendedPC finetune.py):
                 eps-MSE + the variational bound term with the mean frozen
                 (Nichol & Dhariwal 2021, "Improved DDPM", eq. 16 and §3.1).
  karras_sample  the Karras-Heun sampler with churn and classifier-free guidance
                 in x0 space (point_e k_diffusion.py), and BlendedPC's blended
                 edit (BlendedPC k_diffusion.py), for the evaluation.
"""
import math

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F


# ---------------------------------------------------------------------------------------------
# Point-E / Inpaint-E (point_e/models/transformer.py, BlendedPC control blocks)

class Mlp(nn.Module):
    """c_fc (w -> 4w), activation, c_proj (4w -> w)."""

    def __init__(self, w, quick_gelu=False):
        super().__init__()
        self.c_fc = nn.Linear(w, 4 * w)
        self.c_proj = nn.Linear(4 * w, w)
        self.quick = quick_gelu

    def forward(self, x):
        h = self.c_fc(x)
        h = h * torch.sigmoid(1.702 * h) if self.quick else F.gelu(h)  # QuickGELU (CLIP) / exact erf GELU (Point-E)
        return self.c_proj(h)


def fused_attention(qkv, heads):
    """Point-E QKVMultiheadAttention: per head the 3*dh channels are [q | k | v];
    q and k each scaled by dh^-1/4; softmax in float32; no mask."""
    b, t, c = qkv.shape
    dh = c // heads // 3
    x = qkv.view(b, t, heads, 3 * dh).permute(0, 2, 1, 3)  # (b, h, t, 3dh)
    q, k, v = x[..., :dh], x[..., dh:2 * dh], x[..., 2 * dh:]
    s = 1.0 / math.sqrt(math.sqrt(dh))
    w = torch.matmul(q * s, (k * s).transpose(-1, -2))
    w = (w.float() if w.dtype in (torch.float16, torch.bfloat16) else w).softmax(dim=-1).to(qkv.dtype)
    return torch.matmul(w, v).permute(0, 2, 1, 3).reshape(b, t, heads * dh)


class CrossEntityAttention(nn.Module):
    """MultiheadCrossEntityAttention (BlendedPC transformer.py): registration order c_proj, c_kv,
    c_q1, c_q2, zero_conv."""

    def __init__(self, w, tokens):
        super().__init__()
        self.c_proj = nn.Linear(w, w)
        self.c_kv = nn.Linear(w, 2 * w)
        self.c_q1 = nn.Linear(w, w)
        self.c_q2 = nn.Linear(w, w)
        self.zero_conv = nn.Conv1d(tokens, tokens, 1)  # Conv1d over the token axis: mixes token positions


@torch.no_grad()
def tie_zero_conv(weight, bias):
    """Projects one zero_conv (weight [T,T,1], bias [T], T = 2 + N tokens) in place onto the maps
    that treat the N point tokens alike: on the point block a*I + b*(11^T - I), the point rows of
    the text and time columns constant, the text and time rows' point entries constant, the point
    biases constant (the mean over each set: the orthogonal projection, the average over all
    permutations of the points). The text and time tokens' own entries stay free.
    Why: the conv mixes token *positions*, and a point's position is its index in the FPS
    order, which says nothing about where it lies on the shape. Trained freely, the point block's
    entries that differ between indices are noise: in the 40,481-step demo model they were 0.06-0.26
    (row norm) beside a diagonal of 1.2, with a flat singular spectrum, and they enter the
    guidance signal of every point from every other point, masked or not."""
    W = weight[:, :, 0]
    B = W[2:, 2:]
    n = B.shape[0]
    d = torch.diagonal(B).mean()
    o = (B.sum() - torch.diagonal(B).sum()) / max(1, n * (n - 1))
    B.fill_(o)
    B.diagonal().fill_(d)
    for c in (0, 1):
        W[2:, c] = W[2:, c].mean()
        W[c, 2:] = W[c, 2:].mean()
    bias[2:] = bias[2:].mean()


def tie_zero_convs(net_or_state):
    """tie_zero_conv on every control block of an InpaintE, or of its state_dict (an EMA shadow)."""
    sd = net_or_state if isinstance(net_or_state, dict) else dict(net_or_state.named_parameters())
    for k in sd:
        if k.endswith("attn.zero_conv.weight"):
            tie_zero_conv(sd[k], sd[k[:-len("weight")] + "bias"])


class CtrlBlock(nn.Module):
    """ResidualCrossEntityAttentionBlock (BlendedPC transformer.py):
    x += c_proj(attn([c_q1(ln_1 x) + ZC(c_q2(ln1_guidance g)) | c_kv(ln_1 x)])); x += mlp(ln_2 x)."""

    def __init__(self, w, heads, tokens):
        super().__init__()
        self.heads = heads
        self.attn = CrossEntityAttention(w, tokens)
        self.ln_1 = nn.LayerNorm(w)
        self.mlp = Mlp(w)
        self.ln_2 = nn.LayerNorm(w)
        self.ln1_guidance = nn.LayerNorm(w)

    def forward(self, x, g):
        a = self.ln_1(x)
        q = self.attn.c_q1(a) + self.attn.zero_conv(self.attn.c_q2(self.ln1_guidance(g)))
        qkv = torch.cat([q, self.attn.c_kv(a)], dim=-1)
        x = x + self.attn.c_proj(fused_attention(qkv, self.heads))
        return x + self.mlp(self.ln_2(x))


class Backbone(nn.Module):
    def __init__(self, w, layers, heads, tokens):
        super().__init__()
        # Only the control blocks: the engine treats backbone.resblocks.* as optional
        # (never executed by Inpaint-E), and a from-scratch model has none.
        self.ctrl_resblocks = nn.ModuleList([CtrlBlock(w, heads, tokens) for _ in range(layers)])


def timestep_embedding(t, dim):
    """[cos(t f_i), sin(t f_i)], f_i = exp(-ln(10000) i / half) (point_e/models/util.py timestep_embedding)."""
    half = dim // 2
    freqs = torch.exp(-math.log(10000) * torch.arange(half, dtype=torch.float32, device=t.device) / half)
    a = t[:, None].float() * freqs[None]
    return torch.cat([torch.cos(a), torch.sin(a)], dim=-1)


class InpaintE(nn.Module):
    """x [B,6,N] (scaled noisy sample), t [B] int, emb [B,D] (L2-normalised text vector or
    zeros), guidance [B,6,N] (UNSCALED encode() layout) -> [B,12,N] (eps 0..5, v 6..11)."""

    def __init__(self, width=128, layers=4, heads=4, n_points=256, clip_dim=768, init_scale=0.25,
                 zero_conv_init="identity"):
        super().__init__()
        self.cfg = dict(width=width, layers=layers, heads=heads, n_points=n_points, clip_dim=clip_dim)
        self.w, self.heads, self.n_points, self.clip_dim = width, heads, n_points, clip_dim
        self.time_embed = Mlp(width)
        self.ln_pre = nn.LayerNorm(width)
        self.backbone = Backbone(width, layers, heads, n_points + 2)
        self.ln_post = nn.LayerNorm(width)
        self.input_proj = nn.Linear(6, width)
        self.output_proj = nn.Linear(width, 12)
        self.clip_embed = nn.Linear(clip_dim, width)
        self._init(init_scale, zero_conv_init)

    def _init(self, init_scale, zero_conv_init):
        # Point-E init_linear: N(0, init_scale * sqrt(1/width)), zero bias; output_proj zero
        # (point_e/models/configs.py). zero_conv: upstream starts it at 0 because it fine-tunes a
        # pretrained Point-E; from scratch the identity (guidance token i -> token i)
        # gives the index correspondence the blending relies on from the first step.
        std = init_scale * math.sqrt(1.0 / self.w)
        for m in self.modules():
            if isinstance(m, nn.Linear):
                nn.init.normal_(m.weight, std=std)
                nn.init.zeros_(m.bias)
        nn.init.zeros_(self.output_proj.weight)
        nn.init.zeros_(self.output_proj.bias)
        for b in self.backbone.ctrl_resblocks:
            zc = b.attn.zero_conv
            nn.init.zeros_(zc.bias)
            with torch.no_grad():
                zc.weight.zero_()
                if zero_conv_init == "identity":
                    zc.weight[:, :, 0].copy_(torch.eye(zc.weight.shape[0]))

    def tokens(self, v, ce, te):
        # [clip token, time token, input_proj(points)] then ln_pre (_forward_with_cond)
        return self.ln_pre(torch.cat([ce[:, None], te[:, None], self.input_proj(v.transpose(1, 2))], dim=1))

    def forward(self, x, t, emb, guidance):
        te = self.time_embed(timestep_embedding(t, self.w).to(self.input_proj.weight.dtype))
        ce = self.clip_embed(emb * math.sqrt(emb.shape[-1]))  # "unit variance" scaling (CLIPImagePointDiffusionTransformer)
        h = self.tokens(x, ce, te)
        g = self.tokens(guidance, ce, te)  # same input_proj / tokens / ln_pre; never updated (_forward_with_cond)
        for b in self.backbone.ctrl_resblocks:
            h = b(h, g)
        h = self.ln_post(h)[:, 2:]
        return self.output_proj(h).transpose(1, 2)


# ---------------------------------------------------------------------------------------------
# Point-E upsampler (point_e/models/transformer.py CLIPImageGridUpsamplePointDiffusionTransformer)

def plain_attention(qkv, heads, key_bias=None):
    """fused_attention with an additive per-key logit bias [T] (None = plain)."""
    if key_bias is None:
        return fused_attention(qkv, heads)
    b, t, c = qkv.shape
    dh = c // heads // 3
    x = qkv.view(b, t, heads, 3 * dh).permute(0, 2, 1, 3)
    q, k, v = x[..., :dh], x[..., dh:2 * dh], x[..., 2 * dh:]
    s = 1.0 / math.sqrt(math.sqrt(dh))
    w = torch.matmul(q * s, (k * s).transpose(-1, -2)) + key_bias.to(qkv.dtype)
    w = (w.float() if w.dtype in (torch.float16, torch.bfloat16) else w).softmax(dim=-1).to(qkv.dtype)
    return torch.matmul(w, v).permute(0, 2, 1, 3).reshape(b, t, heads * dh)


class PlainAttention(nn.Module):
    def __init__(self, w):
        super().__init__()
        self.c_qkv = nn.Linear(w, 3 * w)
        self.c_proj = nn.Linear(w, w)


class PlainBlock(nn.Module):
    """ResidualAttentionBlock (point_e/models/transformer.py): x += c_proj(attn(c_qkv(ln_1 x))); x += mlp(ln_2 x)."""

    def __init__(self, w, heads):
        super().__init__()
        self.heads = heads
        self.attn = PlainAttention(w)
        self.ln_1 = nn.LayerNorm(w)
        self.mlp = Mlp(w)
        self.ln_2 = nn.LayerNorm(w)

    def forward(self, x, key_bias=None):
        x = x + self.attn.c_proj(plain_attention(self.attn.c_qkv(self.ln_1(x)), self.heads, key_bias))
        return x + self.mlp(self.ln_2(x))


class _PlainBackbone(nn.Module):
    def __init__(self, w, layers, heads):
        super().__init__()
        self.resblocks = nn.ModuleList([PlainBlock(w, heads) for _ in range(layers)])


UPSAMPLE_CHANNEL_SCALES = [2.0, 2.0, 2.0, 0.007843137255, 0.007843137255, 0.007843137255]  # configs.py "upsample"
UPSAMPLE_CHANNEL_BIASES = [0.0, 0.0, 0.0, -1.0, -1.0, -1.0]


class Upsampler(nn.Module):
    """x [B,6,N] (scaled noisy new points), t [B] int, low_res [B,6,M] (UNSCALED base cloud) ->
    [B,12,N]. Sequence [time, grid (grid_tokens), low_res (M), x (N)] (point_e/models/transformer.py CLIPImageGridUpsamplePointDiffusionTransformer); the
    image grid is all zeros (BlendedPC never passes an image), so its grid_tokens identical tokens
    are carried as ONE token whose key counts grid_tokens times (logit + log grid_tokens): exact,
    as the engine does (src/model/upsampler.cpp). full_grid=True builds all of them (a check)."""

    def __init__(self, width=128, layers=4, heads=4, n_points=768, cond_points=256, grid_tokens=256, grid_dim=1024,
                 init_scale=0.25):
        super().__init__()
        self.cfg = dict(width=width, layers=layers, heads=heads, n_points=n_points, cond_points=cond_points,
                        grid_tokens=grid_tokens)
        self.w, self.heads, self.n_points, self.cond_points = width, heads, n_points, cond_points
        self.grid_tokens, self.grid_dim = grid_tokens, grid_dim
        # buffers first: upstream's state_dict order (point_e/models/configs.py "upsample")
        self.register_buffer("channel_scales", torch.tensor(UPSAMPLE_CHANNEL_SCALES, dtype=torch.float32))
        self.register_buffer("channel_biases", torch.tensor(UPSAMPLE_CHANNEL_BIASES, dtype=torch.float32))
        self.time_embed = Mlp(width)
        self.ln_pre = nn.LayerNorm(width)
        self.backbone = _PlainBackbone(width, layers, heads)
        self.ln_post = nn.LayerNorm(width)
        self.input_proj = nn.Linear(6, width)
        self.output_proj = nn.Linear(width, 12)
        self.cond_point_proj = nn.Linear(6, width)
        self.clip_embed = nn.Sequential(nn.LayerNorm(grid_dim), nn.Linear(grid_dim, width))
        std = init_scale * math.sqrt(1.0 / width)  # init_linear (point_e/models/util.py init_linear)
        for m in self.modules():
            if isinstance(m, nn.Linear):
                nn.init.normal_(m.weight, std=std)
                nn.init.zeros_(m.bias)
        nn.init.zeros_(self.output_proj.weight)
        nn.init.zeros_(self.output_proj.bias)

    def forward(self, x, t, low_res, full_grid=False):
        b = x.shape[0]
        dt = self.input_proj.weight.dtype
        te = self.time_embed(timestep_embedding(t, self.w).to(dt))
        low = low_res * self.channel_scales[None, :, None].to(dt) + self.channel_biases[None, :, None].to(dt)
        lt = self.cond_point_proj(low.transpose(1, 2))
        g = self.clip_embed(torch.zeros(1, 1, self.grid_dim, dtype=dt, device=x.device))
        ng = self.grid_tokens if full_grid else 1
        h = torch.cat([te[:, None], g.expand(b, ng, -1), lt, self.input_proj(x.transpose(1, 2))], dim=1)
        h = self.ln_pre(h)
        kb = None
        if not full_grid:
            kb = torch.zeros(h.shape[1], dtype=torch.float32, device=x.device)
            kb[1] = math.log(self.grid_tokens)
        for blk in self.backbone.resblocks:
            h = blk(h, kb)
        h = self.ln_post(h)[:, -self.n_points:]
        return self.output_proj(h).transpose(1, 2)


class UpsamplerAsDenoiser(nn.Module):
    """The InpaintE call signature karras_sample uses: model(x, t, emb, guidance) with the
    guidance slot carrying the upsampler's low_res (emb ignored; guidance scale 0)."""

    def __init__(self, up):
        super().__init__()
        self.up = up

    def forward(self, x, t, emb, low_res):
        return self.up(x, t, low_res)


UPSAMPLE_SIGMA_MAX, UPSAMPLE_S_CHURN = 160.0, 0.0  # point_e/diffusion/sampler.py PointCloudSampler: the upsampler's sampler


@torch.no_grad()
def upsample_sample(up, diff, low_res, steps=64, generator=None, x_T=None, eps=None):
    """The engine's upsampler stage (src/edit/blended.cpp upsample): Karras Heun, sigma_max 160,
    s_churn 0, no guidance, linear schedule. low_res [B,6,M] raw -> [B,6,M+N] raw (the base points
    first, exactly as given)."""
    b = low_res.shape[0]
    shape = (b, 6, up.n_points)
    if x_T is None:
        x_T = torch.randn(shape, generator=generator) * UPSAMPLE_SIGMA_MAX
    if eps is None:
        eps = [torch.randn(shape, generator=generator) for _ in range(steps)]
    emb = torch.zeros(b, 1)
    D, _ = karras_sample(UpsamplerAsDenoiser(up), diff, emb, low_res, steps=steps, sigma_max=UPSAMPLE_SIGMA_MAX,
                         s_churn=UPSAMPLE_S_CHURN, guidance_scale=0.0, x_T=x_T, eps=eps)
    return torch.cat([low_res, unscale_channels(D)], dim=2)


# ---------------------------------------------------------------------------------------------
# Point-E SDF model (point_e/models/sdf.py CrossAttentionPointCloudSDFModel): an encoder of plain blocks over the raw Point-E-frame cloud, a decoder of
# query -> latents cross-attention blocks, ln_post, output_proj -> one value per query.

SDF_KIND = "pointe-sdf"


class SdfCrossAttention(nn.Module):
    def __init__(self, w):
        super().__init__()
        self.c_q = nn.Linear(w, w)
        self.c_kv = nn.Linear(w, 2 * w)
        self.c_proj = nn.Linear(w, w)


class SdfDecoderBlock(nn.Module):
    """q += c_proj(xattn(c_q(ln_1 q), c_kv(ln_2 latents))); q += mlp(ln_3 q). Heads: Q [.., H, dh],
    KV [.., H, 2dh] (per head key then value), both scaled by dh^-1/4."""

    def __init__(self, w, heads):
        super().__init__()
        self.heads = heads
        self.attn = SdfCrossAttention(w)
        self.ln_1 = nn.LayerNorm(w)
        self.ln_2 = nn.LayerNorm(w)
        self.mlp = Mlp(w)
        self.ln_3 = nn.LayerNorm(w)

    def forward(self, q, latents):
        b, m, w = q.shape
        n, h = latents.shape[1], self.heads
        dh = w // h
        qq = self.attn.c_q(self.ln_1(q)).view(b, m, h, dh).permute(0, 2, 1, 3)
        kv = self.attn.c_kv(self.ln_2(latents)).view(b, n, h, 2 * dh).permute(0, 2, 1, 3)
        k, v = kv[..., :dh], kv[..., dh:]
        s = 1.0 / math.sqrt(math.sqrt(dh))
        a = torch.matmul(qq * s, (k * s).transpose(-1, -2)).softmax(dim=-1)
        o = torch.matmul(a, v).permute(0, 2, 1, 3).reshape(b, m, w)
        q = q + self.attn.c_proj(o)
        return q + self.mlp(self.ln_3(q))


class _SdfDecoder(nn.Module):
    def __init__(self, w, layers, heads):
        super().__init__()
        self.resblocks = nn.ModuleList([SdfDecoderBlock(w, heads) for _ in range(layers)])


class PointCloudSDF(nn.Module):
    """forward(x [B,3,M] queries, pc [B,3,N] raw Point-E-frame cloud) -> sdf [B,M]."""

    def __init__(self, width=64, encoder_layers=2, encoder_heads=4, decoder_layers=2, decoder_heads=4,
                 init_scale=0.25):
        super().__init__()
        self.cfg = dict(width=width, encoder_layers=encoder_layers, encoder_heads=encoder_heads,
                        decoder_layers=decoder_layers, decoder_heads=decoder_heads, init_scale=init_scale)
        self.encoder_input_proj = nn.Linear(3, width)
        self.encoder = _PlainBackbone(width, encoder_layers, encoder_heads)
        self.decoder_input_proj = nn.Linear(3, width)
        self.decoder = _SdfDecoder(width, decoder_layers, decoder_heads)
        self.ln_post = nn.LayerNorm(width)
        self.output_proj = nn.Linear(width, 1)
        std = init_scale * math.sqrt(1.0 / width)  # init_linear
        for m in self.modules():
            if isinstance(m, nn.Linear):
                nn.init.normal_(m.weight, std=std)
                nn.init.zeros_(m.bias)

    def encode(self, pc):
        h = self.encoder_input_proj(pc.transpose(1, 2))
        for blk in self.encoder.resblocks:
            h = blk(h)
        return h  # no final LayerNorm on the encoder side

    def predict(self, x, latents):
        q = self.decoder_input_proj(x.transpose(1, 2))
        for blk in self.decoder.resblocks:
            q = blk(q, latents)
        return self.output_proj(self.ln_post(q))[..., 0]

    def forward(self, x, pc):
        return self.predict(x, self.encode(pc))


def sdf_from_config(c):
    return PointCloudSDF(c["width"], c["encoder_layers"], c["encoder_heads"], c["decoder_layers"], c["decoder_heads"],
                         c.get("init_scale", 0.25))


def sdf_file_config(c, step, seconds):
    """The metadata config of an exported SDF model: the keys of the fixture's config
    (shared/fixtures/sdf/fixture.json) plus the training record."""
    return dict(decoder_heads=c["decoder_heads"], decoder_layers=c["decoder_layers"], encoder_heads=c["encoder_heads"],
                encoder_layers=c["encoder_layers"], init_scale=c.get("init_scale", 0.25), n_ctx=c["n_ctx"],
                name="CrossAttentionPointCloudSDFModel", width=c["width"], sign="negative inside",
                trained_steps=step, trained_minutes=round(seconds / 60, 1), source="scripts/train (procedural furniture)",
                train_config=c)


# ---------------------------------------------------------------------------------------------
# CLIP text tower (clip/model.py CLIP.encode_text)

class TextAttention(nn.Module):
    """nn.MultiheadAttention's parameters: in_proj [3w, w] = [W_q; W_k; W_v], out_proj."""

    def __init__(self, w, heads):
        super().__init__()
        self.heads = heads
        self.in_proj_weight = nn.Parameter(torch.empty(3 * w, w))
        self.in_proj_bias = nn.Parameter(torch.zeros(3 * w))
        self.out_proj = nn.Linear(w, w)
        nn.init.xavier_uniform_(self.in_proj_weight)

    def forward(self, x, mask):
        b, t, w = x.shape
        h = self.heads
        q, k, v = F.linear(x, self.in_proj_weight, self.in_proj_bias).split(w, dim=-1)
        q, k, v = (z.view(b, t, h, w // h).transpose(1, 2) for z in (q, k, v))
        s = torch.matmul(q / math.sqrt(w // h), k.transpose(-1, -2)) + mask.to(q.dtype)
        o = torch.matmul(s.softmax(dim=-1), v).transpose(1, 2).reshape(b, t, w)
        return self.out_proj(o)


class TextBlock(nn.Module):
    def __init__(self, w, heads):
        super().__init__()
        self.attn = TextAttention(w, heads)
        self.ln_1 = nn.LayerNorm(w)
        self.mlp = Mlp(w, quick_gelu=True)
        self.ln_2 = nn.LayerNorm(w)

    def forward(self, x, mask):
        x = x + self.attn(self.ln_1(x), mask)
        return x + self.mlp(self.ln_2(x))


class _Resblocks(nn.Module):
    def __init__(self, w, layers, heads):
        super().__init__()
        self.resblocks = nn.ModuleList([TextBlock(w, heads) for _ in range(layers)])


class ClipText(nn.Module):
    """tokens [B, 77] -> encode_text [B, E] (not normalised)."""

    def __init__(self, vocab, width=128, layers=3, heads=2, embed_dim=768, context=77):
        super().__init__()
        self.cfg = dict(width=width, layers=layers, heads=heads, context=context, embed_dim=embed_dim, vocab=vocab)
        self.token_embedding = nn.Embedding(vocab, width)
        self.positional_embedding = nn.Parameter(torch.randn(context, width) * 0.01)
        self.transformer = _Resblocks(width, layers, heads)
        self.ln_final = nn.LayerNorm(width)
        self.text_projection = nn.Parameter(torch.randn(width, embed_dim) * width ** -0.5)
        self.logit_scale = nn.Parameter(torch.tensor([math.log(1 / 0.07)]))  # unused, kept for the layout
        nn.init.normal_(self.token_embedding.weight, std=0.02)
        for blk in self.transformer.resblocks:
            nn.init.normal_(blk.attn.out_proj.weight, std=width ** -0.5 * (2 * layers) ** -0.5)
            nn.init.zeros_(blk.attn.out_proj.bias)
            nn.init.normal_(blk.mlp.c_fc.weight, std=(2 * width) ** -0.5)
            nn.init.normal_(blk.mlp.c_proj.weight, std=width ** -0.5 * (2 * layers) ** -0.5)

    def forward(self, tokens):
        eot = tokens.argmax(dim=-1)  # EOT is the largest id (CLIP.encode_text)
        t = int(eot.max().item()) + 1  # causal: positions after the last EOT never matter (exact)
        x = self.token_embedding(tokens[:, :t]) + self.positional_embedding[:t]
        mask = torch.full((t, t), float("-inf"), device=tokens.device).triu(1)
        for blk in self.transformer.resblocks:
            x = blk(x, mask)
        x = self.ln_final(x)
        return x[torch.arange(x.shape[0], device=x.device), eot] @ self.text_projection


def text_vectors(clip, tokens):
    """Point-E's conditioning vector: encode_text / ||encode_text|| (pretrained_clip.py ImageCLIP.embed_text)."""
    e = clip(tokens)
    return e / e.norm(dim=-1, keepdim=True)


# ---------------------------------------------------------------------------------------------
# PointNet part segmentation (fxia22 pointnet/model.py)

class STN3d(nn.Module):
    def __init__(self):
        super().__init__()
        self.conv1, self.conv2, self.conv3 = nn.Conv1d(3, 64, 1), nn.Conv1d(64, 128, 1), nn.Conv1d(128, 1024, 1)
        self.fc1, self.fc2, self.fc3 = nn.Linear(1024, 512), nn.Linear(512, 256), nn.Linear(256, 9)
        self.bn1, self.bn2, self.bn3 = nn.BatchNorm1d(64), nn.BatchNorm1d(128), nn.BatchNorm1d(1024)
        self.bn4, self.bn5 = nn.BatchNorm1d(512), nn.BatchNorm1d(256)

    def forward(self, x):
        x = F.relu(self.bn1(self.conv1(x)))
        x = F.relu(self.bn2(self.conv2(x)))
        x = F.relu(self.bn3(self.conv3(x)))
        x = x.max(dim=2)[0]
        x = F.relu(self.bn4(self.fc1(x)))
        x = F.relu(self.bn5(self.fc2(x)))
        x = self.fc3(x) + torch.eye(3, device=x.device).flatten()[None]
        return x.view(-1, 3, 3)


class PointNetFeat(nn.Module):
    def __init__(self):
        super().__init__()
        self.stn = STN3d()
        self.conv1, self.conv2, self.conv3 = nn.Conv1d(3, 64, 1), nn.Conv1d(64, 128, 1), nn.Conv1d(128, 1024, 1)
        self.bn1, self.bn2, self.bn3 = nn.BatchNorm1d(64), nn.BatchNorm1d(128), nn.BatchNorm1d(1024)

    def forward(self, x):
        n = x.shape[2]
        trans = self.stn(x)
        x = torch.bmm(x.transpose(2, 1), trans).transpose(2, 1)  # each point (row vector) times trans
        x = F.relu(self.bn1(self.conv1(x)))
        pointfeat = x
        x = F.relu(self.bn2(self.conv2(x)))
        x = self.bn3(self.conv3(x))  # no ReLU
        g = x.max(dim=2, keepdim=True)[0].expand(-1, -1, n)
        return torch.cat([g, pointfeat], dim=1), trans  # global first (1088)


class PointNetSeg(nn.Module):
    """points [B, 3, N] (ShapeTalk frame, mean-centred, unit max norm) -> log-probs [B, N, k]."""

    def __init__(self, k):
        super().__init__()
        self.k = k
        self.feat = PointNetFeat()
        self.conv1, self.conv2 = nn.Conv1d(1088, 512, 1), nn.Conv1d(512, 256, 1)
        self.conv3, self.conv4 = nn.Conv1d(256, 128, 1), nn.Conv1d(128, k, 1)
        self.bn1, self.bn2, self.bn3 = nn.BatchNorm1d(512), nn.BatchNorm1d(256), nn.BatchNorm1d(128)

    def forward(self, x):
        x, trans = self.feat(x)
        x = F.relu(self.bn1(self.conv1(x)))
        x = F.relu(self.bn2(self.conv2(x)))
        x = F.relu(self.bn3(self.conv3(x)))
        x = self.conv4(x).transpose(2, 1)
        return F.log_softmax(x, dim=-1), trans


def segmenter_input(shapetalk_points):
    """segment::center_unit_sphere_mean: centre by the mean, divide by the max norm (BlendedPC segment_pointcloud)."""
    p = shapetalk_points - shapetalk_points.mean(axis=-2, keepdims=True)
    return p / np.linalg.norm(p, axis=-1).max(axis=-1)[..., None, None]


# ---------------------------------------------------------------------------------------------
# PointNet shape classifier (changeit3d PointcloudClassifier, describe_pc_clf defaults; the engine's
# src/model/shape_classifier.cpp)

CLS_CONV_DIMS = [3, 64, 64, 128, 128, 1024]


class PointNetCls(nn.Module):
    """points [B, 3, N] (center_in_unit_sphere) -> logits [B, C]. Names: encoder.pre_pooling_feature
    {0,3,6,9,12} Conv1d(k=1) / {1,4,...} BN / ReLU (the last layer too); max over points;
    decoder 0 Linear(1024, 512, no bias), 1 BN, 2 ReLU, 3 Linear(512, 256, no bias), 4 BN, 5 ReLU,
    6 Dropout, 7 Linear(256, C)."""

    def __init__(self, n_classes, dropout=0.2):
        super().__init__()
        layers = []
        for i in range(5):
            layers += [nn.Conv1d(CLS_CONV_DIMS[i], CLS_CONV_DIMS[i + 1], 1), nn.BatchNorm1d(CLS_CONV_DIMS[i + 1]),
                       nn.ReLU()]
        self.encoder = nn.Module()
        self.encoder.pre_pooling_feature = nn.Sequential(*layers)
        self.decoder = nn.Sequential(nn.Linear(1024, 512, bias=False), nn.BatchNorm1d(512), nn.ReLU(),
                                     nn.Linear(512, 256, bias=False), nn.BatchNorm1d(256), nn.ReLU(),
                                     nn.Dropout(dropout), nn.Linear(256, n_classes))

    def forward(self, x):
        return self.decoder(self.encoder.pre_pooling_feature(x).max(dim=2)[0])


def center_in_unit_sphere(pc):
    """changeit3d in_out/pointcloud.py center_in_unit_sphere on [..., N, 3] (numpy): per axis minus
    (max + min) / 2, then divided by the largest norm (the classifier's input transform)."""
    pc = np.asarray(pc, np.float32)
    pc = pc - ((pc.max(axis=-2, keepdims=True) + pc.min(axis=-2, keepdims=True)) / 2.0)
    return pc / np.linalg.norm(pc, axis=-1).max(axis=-1)[..., None, None]


# ---------------------------------------------------------------------------------------------
# Diffusion (point_e/diffusion/gaussian_diffusion.py, k_diffusion.py)

def cosine_betas(T=1024):
    def abar(tau):
        return math.cos((tau + 0.008) / 1.008 * math.pi / 2) ** 2
    return np.array([min(1 - abar((i + 1) / T) / abar(i / T), 0.999) for i in range(T)], np.float64)


def _normal_kl(mean1, logvar1, mean2, logvar2):
    return 0.5 * (-1.0 + logvar2 - logvar1 + torch.exp(logvar1 - logvar2) + (mean1 - mean2) ** 2 * torch.exp(-logvar2))


def _std_normal_cdf(x):
    return 0.5 * (1.0 + torch.erf(x / math.sqrt(2.0)))


def _discretized_gaussian_log_likelihood(x, means, log_scales, half_bin=1.0 / 255):
    """log P(x) under N(means, exp(log_scales)^2) integrated over [x - half_bin, x + half_bin],
    with open edge bins at +-1 (Improved DDPM's decoder term L_0)."""
    c = x - means
    inv = torch.exp(-log_scales)
    cdf_plus = _std_normal_cdf(inv * (c + half_bin))
    cdf_min = _std_normal_cdf(inv * (c - half_bin))
    log_cdf_plus = torch.log(cdf_plus.clamp(min=1e-12))
    log_one_minus_cdf_min = torch.log((1.0 - cdf_min).clamp(min=1e-12))
    log_delta = torch.log((cdf_plus - cdf_min).clamp(min=1e-12))
    return torch.where(x < -0.999, log_cdf_plus, torch.where(x > 0.999, log_one_minus_cdf_min, log_delta))


def linear_betas(T=1024):
    """Point-E's "linear" schedule (the upsampler's, point_e/diffusion/gaussian_diffusion.py get_named_beta_schedule): linspace(1e-4 k, 0.02 k, T), k = 1000/T."""
    k = 1000.0 / T
    return np.linspace(1e-4 * k, 0.02 * k, T, dtype=np.float64)


class Diffusion:
    """Gaussian diffusion, cosine (base) or linear (upsampler) schedule, epsilon prediction,
    learned-range variance."""

    def __init__(self, T=1024, schedule="cosine"):
        self.T = T
        b = cosine_betas(T) if schedule == "cosine" else linear_betas(T)
        ac = np.cumprod(1.0 - b)
        ac_prev = np.append(1.0, ac[:-1])
        post_var = b * (1.0 - ac_prev) / (1.0 - ac)
        self.np = dict(betas=b, ac=ac)
        tab = dict(
            sqrt_ac=np.sqrt(ac), sqrt_1m_ac=np.sqrt(1.0 - ac),
            sqrt_recip_ac=np.sqrt(1.0 / ac), sqrt_recipm1_ac=np.sqrt(1.0 / ac - 1),
            post_logvar_clipped=np.log(np.append(post_var[1], post_var[1:])),  # entry 0 <- entry 1 (GaussianDiffusion)
            log_betas=np.log(b),
            coef1=b * np.sqrt(ac_prev) / (1.0 - ac), coef2=(1.0 - ac_prev) * np.sqrt(1.0 - b) / (1.0 - ac),
        )
        self.tab = {k: torch.tensor(v, dtype=torch.float64) for k, v in tab.items()}

    def _g(self, name, t, like):
        # Table values in float64, cast to float32 when gathered (GaussianDiffusion).
        return self.tab[name].to(t.device)[t].to(like.dtype).view(-1, *([1] * (like.dim() - 1)))

    def q_sample(self, x0, t, noise):
        return self._g("sqrt_ac", t, x0) * x0 + self._g("sqrt_1m_ac", t, x0) * noise

    def training_losses(self, out, x0, x_t, t, noise):
        """out [B, 2C, N] model output on (x_t, t). Returns per-example (mse, vb) in bits for vb."""
        C = x0.shape[1]
        eps, v = out[:, :C], out[:, C:]
        mse = ((noise - eps) ** 2).mean(dim=(1, 2))
        # VB with the mean frozen: only the variance is trained by this term.
        eps_d = eps.detach()
        frac = (v + 1) / 2
        logvar = frac * self._g("log_betas", t, x0) + (1 - frac) * self._g("post_logvar_clipped", t, x0)
        x0_pred = self._g("sqrt_recip_ac", t, x0) * x_t - self._g("sqrt_recipm1_ac", t, x0) * eps_d
        mean = self._g("coef1", t, x0) * x0_pred + self._g("coef2", t, x0) * x_t
        true_mean = self._g("coef1", t, x0) * x0 + self._g("coef2", t, x0) * x_t
        true_logvar = self._g("post_logvar_clipped", t, x0)
        kl = _normal_kl(true_mean, true_logvar, mean, logvar).mean(dim=(1, 2)) / math.log(2.0)
        nll = -_discretized_gaussian_log_likelihood(x0, mean, 0.5 * logvar).mean(dim=(1, 2)) / math.log(2.0)
        vb = torch.where(t == 0, nll, kl)
        return mse, vb

    # --- Karras view (k_diffusion.py GaussianToKarrasDenoiser) ---
    def sigma_to_t(self, sigma):
        ac = self.np["ac"]
        a = 1.0 / (sigma * sigma + 1.0)
        if a > ac[0]:
            return 0
        if a <= ac[-1]:
            return self.T - 1
        idx = np.arange(self.T, dtype=np.float64)
        return int(np.interp(a, ac[::-1], idx[::-1]))  # linear in (abar_i, i), then truncated

    def x0_from_eps(self, x_vp, t, eps):
        """t: an int for the whole batch, or a LongTensor [B] (one per example)."""
        if torch.is_tensor(t):
            return self._g("sqrt_recip_ac", t, x_vp) * x_vp - self._g("sqrt_recipm1_ac", t, x_vp) * eps
        ac = float(self.np["ac"][t])
        return np.float32(math.sqrt(1 / ac)) * x_vp - np.float32(math.sqrt(1 / ac - 1)) * eps


# ---------------------------------------------------------------------------------------------
# Channels (point_e/diffusion/sampler.py PointCloudSampler): the diffusion runs on coords x2 and RGB x(2/255) - 1.

def scale_channels(raw):
    """raw [B, 6, N] (xyz, RGB 0..255) -> model space."""
    s = raw.clone()
    s[:, 3:] = s[:, 3:] * (2.0 / 255.0) - 1.0
    s[:, :3] = s[:, :3] * 2.0
    return s


def unscale_channels(x):
    r = x.clone()
    r[:, :3] = r[:, :3] / 2.0
    r[:, 3:] = (r[:, 3:] + 1.0) / (2.0 / 255.0)
    return r


def masked_guidance(full_guidance, mask):
    """Edit-pass guidance (BlendedPC run_inference.py): part points -> (0, 0, 0, 255, 255, 255); kept unchanged.
    full_guidance [B, 6, N] raw, mask [B, N] bool (True = part to edit)."""
    g = full_guidance.clone()
    m = mask[:, None, :].expand_as(g)
    fill = torch.tensor([0, 0, 0, 255, 255, 255], dtype=g.dtype, device=g.device)[None, :, None].expand_as(g)
    return torch.where(m, fill, g)


GUIDANCE_SCALE = 3.0  # BlendedPC sampler: stage-1 CFG scale, on x0
STEPS, SIGMA_MIN, SIGMA_MAX, S_CHURN = 64, 1e-3, 120.0, 3.0  # point_e sampler.py: the base model's sampler


def karras_sigmas(steps, sigma_min=SIGMA_MIN, sigma_max=SIGMA_MAX, rho=7.0):
    ramp = np.linspace(0, 1, steps, dtype=np.float32).astype(np.float64)
    lo, hi = sigma_min ** (1 / rho), sigma_max ** (1 / rho)
    s = (hi + ramp * (lo - hi)) ** rho
    return np.append(s, 0.0)


def churn_gamma(steps, s_churn=S_CHURN):
    """The churn factor of every step (k_diffusion.py sample_heun): sigma-hat = sigma (1 + gamma)."""
    return min(s_churn / steps, math.sqrt(2) - 1)


def cfg_x0(c, u, scale):
    """Classifier-free guidance on x0 (BlendedPC sampler.py): u + scale (c - u)."""
    return u + scale * (c - u)


@torch.no_grad()
def denoise(model, diff, x, sigma, emb, guidance, scale):
    """GaussianToKarrasDenoiser + CFG in x0 space (k_diffusion.py). x [B,6,N] Karras state."""
    t = diff.sigma_to_t(sigma)
    c_in = 1.0 / math.sqrt(sigma * sigma + 1.0)
    xv = x * np.float32(c_in)
    b = x.shape[0]
    tt = torch.full((b,), t, dtype=torch.long, device=x.device)
    if scale not in (0.0, 1.0):
        out = model(torch.cat([xv, xv]), torch.cat([tt, tt]), torch.cat([emb, torch.zeros_like(emb)]),
                    torch.cat([guidance, guidance]))
        x0 = diff.x0_from_eps(torch.cat([xv, xv]), t, out[:, :6]).clamp(-1, 1)
        return cfg_x0(x0[:b], x0[b:], scale)
    out = model(xv, tt, emb, guidance)
    return diff.x0_from_eps(xv, t, out[:, :6]).clamp(-1, 1)


@torch.no_grad()
def karras_sample(model, diff, emb, guidance, steps=STEPS, sigma_max=SIGMA_MAX, sigma_min=SIGMA_MIN, s_churn=S_CHURN,
                  guidance_scale=GUIDANCE_SCALE, generator=None, x_T=None, eps=None, start=0, pin=None, record=False):
    """Heun with churn (k_diffusion.py sample_heun). Returns (last x0 prediction [B,6,N] scaled, trajectory).
    x_T / eps: the initial noise and per-step churn noises to reuse (drawn if None);
    start: first step (the edit pass starts at tau from the copy's x_{tau-1});
    pin: (trajectory, kept mask [B,N]) -- after every step i, x[kept] <- trajectory[i][kept]
    (BlendedPC k_diffusion.py)."""
    sig = karras_sigmas(steps, sigma_min, sigma_max)
    shape = guidance.shape
    dev = guidance.device
    if x_T is None:
        x_T = torch.randn(shape, generator=generator, device=dev) * sigma_max
    if eps is None:
        eps = [torch.randn(shape, generator=generator, device=dev) for _ in range(steps)]
    x = x_T.clone() if start == 0 else pin[0][start - 1].clone()
    gamma = churn_gamma(steps, s_churn)
    traj, D = [], None
    for i in range(start, steps):
        s_i = sig[i]
        s_hat = s_i * (1 + gamma)
        if gamma > 0:
            x = x + eps[i] * np.float32(math.sqrt(s_hat ** 2 - s_i ** 2))
        D = denoise(model, diff, x, s_hat, emb, guidance, guidance_scale)
        d = (x - D) / np.float32(s_hat)
        dt = np.float32(sig[i + 1] - s_hat)
        if sig[i + 1] == 0:
            x = x + d * dt
        else:
            x2 = x + d * dt
            D2 = denoise(model, diff, x2, sig[i + 1], emb, guidance, guidance_scale)
            d2 = (x2 - D2) / np.float32(sig[i + 1])
            x = x + (d + d2) * (dt / 2)
        if pin is not None:
            keep = pin[1][:, None, :].expand_as(x)
            x = torch.where(keep, pin[0][i], x)
        if record:
            traj.append(x.clone())
    return D, (x_T, eps, traj)


@torch.no_grad()
def blended_edit(model, diff, full_guidance, mask, copy_emb, edit_emb, steps=STEPS, t_r=20, guidance_scale=GUIDANCE_SCALE,
                 generator=None, mode="blend"):
    """BlendedPC (k_diffusion.py): copy pass with the full guidance and "COPY"; edit pass with the masked
    guidance and the prompt, from step tau = steps - t_r, kept points pinned to the copy
    trajectory. full_guidance [B,6,N] raw, mask [B,N] True = edited part. Returns raw
    (edited [B,6,N], copy [B,6,N])."""
    copy0, (x_T, eps, traj) = karras_sample(model, diff, copy_emb, full_guidance, steps=steps,
                                            guidance_scale=guidance_scale, generator=generator, record=True)
    g_edit = masked_guidance(full_guidance, mask)
    if mode == "inpaint-only":
        out, _ = karras_sample(model, diff, edit_emb, g_edit, steps=steps, guidance_scale=guidance_scale,
                               x_T=x_T, eps=eps)
    else:
        tau = steps - t_r
        out, _ = karras_sample(model, diff, edit_emb, g_edit, steps=steps, guidance_scale=guidance_scale,
                               x_T=x_T, eps=eps, start=tau, pin=(traj, ~mask))
    return unscale_channels(out), unscale_channels(copy0)


# ---------------------------------------------------------------------------------------------
# Checkpoint helpers

def build_models(cfg, vocab):
    m = InpaintE(cfg["width"], cfg["layers"], cfg["heads"], cfg["points"], cfg["embed_dim"],
                 zero_conv_init=cfg.get("zero_conv_init", "identity"))
    c = ClipText(vocab, cfg["text_width"], cfg["text_layers"], cfg["text_heads"], cfg["embed_dim"])
    return m, c
