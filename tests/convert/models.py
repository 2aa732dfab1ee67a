"""PyTorch networks with the upstream state_dict names, written by this project
(point_e/models/transformer.py, BlendedPC's control blocks, openai/CLIP clip/model.py,
changeit3d PointcloudClassifier, fxia22 pointnet/model.py). They are the
project's own code: only names, shapes and formulas follow upstream.
"""
import math
from collections import OrderedDict

import torch
import torch.nn as nn
import torch.nn.functional as F


# ---------------------------------------------------------------------------------------------
# Point-E family (point_e/models/transformer.py; BlendedPC control blocks)

class Mlp(nn.Module):
    def __init__(self, w):
        super().__init__()
        self.c_fc = nn.Linear(w, 4 * w)
        self.c_proj = nn.Linear(4 * w, w)

    def forward(self, x):
        return self.c_proj(F.gelu(self.c_fc(x)))  # exact erf GELU


def fused_attention(qkv, heads):
    """Point-E's kernel: per head the 3*dh channels are [q | k | v]; scale dh^-1/4 on q and k."""
    b, t, c = qkv.shape
    dh = c // heads // 3
    x = qkv.view(b, t, heads, 3 * dh)
    q, k, v = x[..., :dh], x[..., dh:2 * dh], x[..., 2 * dh:]
    s = 1.0 / math.sqrt(math.sqrt(dh))
    wgt = torch.einsum("bthc,bshc->bhts", q * s, k * s).float().softmax(dim=-1)
    return torch.einsum("bhts,bshc->bthc", wgt, v).reshape(b, t, heads * dh)


class PlainAttention(nn.Module):
    def __init__(self, w):
        super().__init__()
        self.c_proj = nn.Linear(w, w)  # BlendedPC registers c_proj first
        self.c_qkv = nn.Linear(w, 3 * w)


class PlainBlock(nn.Module):
    def __init__(self, w, heads):
        super().__init__()
        self.heads = heads
        self.attn = PlainAttention(w)
        self.ln_1 = nn.LayerNorm(w)
        self.mlp = Mlp(w)
        self.ln_2 = nn.LayerNorm(w)

    def forward(self, x):
        x = x + self.attn.c_proj(fused_attention(self.attn.c_qkv(self.ln_1(x)), self.heads))
        return x + self.mlp(self.ln_2(x))


class CrossEntityAttention(nn.Module):
    def __init__(self, w, tokens):
        super().__init__()
        self.c_proj = nn.Linear(w, w)
        self.c_kv = nn.Linear(w, 2 * w)
        self.c_q1 = nn.Linear(w, w)
        self.c_q2 = nn.Linear(w, w)
        self.zero_conv = nn.Conv1d(tokens, tokens, 1)  # mixes token positions (BlendedPC zero_conv)


class CtrlBlock(nn.Module):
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
    def __init__(self, w, layers, heads, tokens, ctrl):
        super().__init__()
        self.resblocks = nn.ModuleList([PlainBlock(w, heads) for _ in range(layers)])
        if ctrl:
            self.ctrl_resblocks = nn.ModuleList([CtrlBlock(w, heads, tokens) for _ in range(layers)])


def timestep_embedding(t, dim):
    half = dim // 2
    freqs = torch.exp(-math.log(10000) * torch.arange(half, dtype=torch.float32) / half)
    a = t[:, None].float() * freqs[None]
    return torch.cat([torch.cos(a), torch.sin(a)], dim=-1)


class PointETextVec(nn.Module):
    """base40M-textvec (CLIPImagePointDiffusionTransformer); ctrl=True adds BlendedPC's
    create_control_layers() blocks (Inpaint-E)."""

    def __init__(self, w, layers, heads, n_points, ctrl=True, clip_dim=768):
        super().__init__()
        self.w, self.heads = w, heads
        self.time_embed = Mlp(w)
        self.ln_pre = nn.LayerNorm(w)
        self.backbone = Backbone(w, layers, heads, n_points + 2, ctrl)
        self.ln_post = nn.LayerNorm(w)
        self.input_proj = nn.Linear(6, w)
        self.output_proj = nn.Linear(w, 12)
        self.clip_embed = nn.Linear(clip_dim, w)

    def tokens(self, v, ce, te):
        return self.ln_pre(torch.cat([ce[:, None], te[:, None], self.input_proj(v.transpose(1, 2))], dim=1))

    def forward(self, x, t, emb, guidance=None):
        te = self.time_embed(timestep_embedding(t, self.w))
        ce = self.clip_embed(emb * math.sqrt(emb.shape[-1]))
        h = self.tokens(x, ce, te)
        if guidance is None:
            for b in self.backbone.resblocks:
                h = b(h)
        else:
            g = self.tokens(guidance, ce, te)  # the same tensor for every block (_forward_with_cond)
            for b in self.backbone.ctrl_resblocks:
                h = b(h, g)
        h = self.ln_post(h)[:, 2:]
        return self.output_proj(h).transpose(1, 2)


class Spice(nn.Module):
    """Stands in for BlendedPC's Lightning module: the net is its attribute `model`."""

    def __init__(self, net):
        super().__init__()
        self.model = net


class Upsampler(nn.Module):
    """Point-E `upsample` (CLIPImageGridUpsamplePointDiffusionTransformer), zero image grid."""

    def __init__(self, w, layers, heads, grid_dim=1024, grid_tokens=256):
        super().__init__()
        self.w, self.grid_tokens, self.grid_dim = w, grid_tokens, grid_dim
        self.register_buffer("channel_scales", torch.tensor([2, 2, 2] + [0.007843137255] * 3, dtype=torch.float32))
        self.register_buffer("channel_biases", torch.tensor([0, 0, 0, -1, -1, -1], dtype=torch.float32))
        self.time_embed = Mlp(w)
        self.ln_pre = nn.LayerNorm(w)
        self.backbone = Backbone(w, layers, heads, 0, ctrl=False)
        self.ln_post = nn.LayerNorm(w)
        self.input_proj = nn.Linear(6, w)
        self.output_proj = nn.Linear(w, 12)
        self.cond_point_proj = nn.Linear(6, w)
        self.clip_embed = nn.Sequential(nn.LayerNorm(grid_dim), nn.Linear(grid_dim, w))

    def forward(self, x, t, low_res):
        b = x.shape[0]
        te = self.time_embed(timestep_embedding(t, self.w))
        lr = low_res * self.channel_scales[None, :, None] + self.channel_biases[None, :, None]
        lr = self.cond_point_proj(lr.transpose(1, 2))
        grid = self.clip_embed(torch.zeros(b, self.grid_tokens, self.grid_dim))
        h = self.ln_pre(torch.cat([te[:, None], grid, lr, self.input_proj(x.transpose(1, 2))], dim=1))
        for blk in self.backbone.resblocks:
            h = blk(h)
        h = self.ln_post(h)[:, 1 + self.grid_tokens + low_res.shape[2]:]
        return self.output_proj(h).transpose(1, 2)


class SdfEncoderAttention(nn.Module):
    def __init__(self, w):
        super().__init__()
        self.c_qkv = nn.Linear(w, 3 * w)  # upstream order: c_qkv, then c_proj
        self.c_proj = nn.Linear(w, w)


class SdfEncoderBlock(nn.Module):
    def __init__(self, w, heads):
        super().__init__()
        self.heads = heads
        self.attn = SdfEncoderAttention(w)
        self.ln_1 = nn.LayerNorm(w)
        self.mlp = Mlp(w)
        self.ln_2 = nn.LayerNorm(w)

    def forward(self, x):
        x = x + self.attn.c_proj(fused_attention(self.attn.c_qkv(self.ln_1(x)), self.heads))
        return x + self.mlp(self.ln_2(x))


class SdfCrossAttention(nn.Module):
    def __init__(self, w):
        super().__init__()
        self.c_q = nn.Linear(w, w)
        self.c_kv = nn.Linear(w, 2 * w)
        self.c_proj = nn.Linear(w, w)


class SdfDecoderBlock(nn.Module):
    """Perceiver cross-attention block: per head, kv channels are [k | v]; scale dh^-1/4 on both."""

    def __init__(self, w, heads):
        super().__init__()
        self.heads = heads
        self.attn = SdfCrossAttention(w)
        self.ln_1 = nn.LayerNorm(w)
        self.ln_2 = nn.LayerNorm(w)
        self.mlp = Mlp(w)
        self.ln_3 = nn.LayerNorm(w)

    def forward(self, x, data):
        q = self.attn.c_q(self.ln_1(x))
        kv = self.attn.c_kv(self.ln_2(data))
        b, m, w = q.shape
        n = kv.shape[1]
        dh = w // self.heads
        q = q.view(b, m, self.heads, dh)
        kv = kv.view(b, n, self.heads, 2 * dh)
        k, v = kv[..., :dh], kv[..., dh:]
        s = 1.0 / math.sqrt(math.sqrt(dh))
        wgt = torch.einsum("bthc,bshc->bhts", q * s, k * s).float().softmax(dim=-1)
        a = torch.einsum("bhts,bshc->bthc", wgt, v).reshape(b, m, w)
        x = x + self.attn.c_proj(a)
        return x + self.mlp(self.ln_3(x))


class SdfStack(nn.Module):
    def __init__(self, blocks):
        super().__init__()
        self.resblocks = nn.ModuleList(blocks)


class SdfModel(nn.Module):
    """Point-E's point cloud -> SDF model (state_dict names of CrossAttentionPointCloudSDFModel)."""

    def __init__(self, w, enc_layers, enc_heads, dec_layers, dec_heads):
        super().__init__()
        self.encoder_input_proj = nn.Linear(3, w)
        self.encoder = SdfStack([SdfEncoderBlock(w, enc_heads) for _ in range(enc_layers)])
        self.decoder_input_proj = nn.Linear(3, w)
        self.decoder = SdfStack([SdfDecoderBlock(w, dec_heads) for _ in range(dec_layers)])
        self.ln_post = nn.LayerNorm(w)
        self.output_proj = nn.Linear(w, 1)

    def encode(self, clouds):
        h = self.encoder_input_proj(clouds.permute(0, 2, 1))
        for blk in self.encoder.resblocks:
            h = blk(h)
        return h

    def forward(self, queries, clouds):
        lat = self.encode(clouds)
        x = self.decoder_input_proj(queries.permute(0, 2, 1))
        for blk in self.decoder.resblocks:
            x = blk(x, lat)
        return lat, self.output_proj(self.ln_post(x))[..., 0]


def randomize(module, seed, scale=1.0):
    """Non-trivial random values for every parameter and float buffer (LayerNorm affine too),
    so that a wrong mapping or transposition shows in the outputs."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for name, p in module.named_parameters():
            if p.dim() >= 2:
                fan_in = p[0].numel()
                p.copy_(torch.randn(p.shape, generator=g) * scale / math.sqrt(fan_in))
            elif name.endswith("weight"):
                p.copy_(1.0 + 0.1 * torch.randn(p.shape, generator=g))
            else:
                p.copy_(0.1 * torch.randn(p.shape, generator=g))
        for name, b in module.named_buffers():
            if name.endswith("running_mean"):
                b.copy_(0.2 * torch.randn(b.shape, generator=g))
            elif name.endswith("running_var"):
                b.copy_(0.5 + torch.rand(b.shape, generator=g))
    return module


# ---------------------------------------------------------------------------------------------
# OpenAI CLIP (names of clip/model.py)

class QuickGelu(nn.Module):
    def forward(self, x):
        return x * torch.sigmoid(1.702 * x)


class ClipBlock(nn.Module):
    def __init__(self, w, heads):
        super().__init__()
        self.attn = nn.MultiheadAttention(w, heads)  # in_proj_weight rows [q | k | v]
        self.ln_1 = nn.LayerNorm(w)
        self.mlp = nn.Sequential(OrderedDict([("c_fc", nn.Linear(w, 4 * w)), ("gelu", QuickGelu()),
                                              ("c_proj", nn.Linear(4 * w, w))]))
        self.ln_2 = nn.LayerNorm(w)

    def forward(self, x, mask):
        # x [T, B, W] (sequence first, like nn.MultiheadAttention's default)
        y = self.ln_1(x)
        x = x + self.attn(y, y, y, need_weights=False, attn_mask=mask)[0]
        return x + self.mlp(self.ln_2(x))


class ClipTransformer(nn.Module):
    def __init__(self, w, layers, heads):
        super().__init__()
        self.resblocks = nn.ModuleList([ClipBlock(w, heads) for _ in range(layers)])

    def forward(self, x, mask):
        for b in self.resblocks:
            x = b(x, mask)
        return x


class ClipVisual(nn.Module):
    def __init__(self, w, layers, heads, patch, image, embed):
        super().__init__()
        grid = image // patch
        self.class_embedding = nn.Parameter(torch.zeros(w))
        self.positional_embedding = nn.Parameter(torch.zeros(grid * grid + 1, w))
        self.proj = nn.Parameter(torch.zeros(w, embed))
        self.conv1 = nn.Conv2d(3, w, patch, stride=patch, bias=False)
        self.ln_pre = nn.LayerNorm(w)
        self.transformer = ClipTransformer(w, layers, heads)
        self.ln_post = nn.LayerNorm(w)

    def forward(self, img):
        x = self.conv1(img)  # [B, W, g, g]
        x = x.flatten(2).transpose(1, 2)  # row-major patches
        cls = self.class_embedding[None, None].expand(x.shape[0], 1, -1)
        x = torch.cat([cls, x], dim=1) + self.positional_embedding[None]
        x = self.ln_pre(x).transpose(0, 1)
        x = self.transformer(x, None).transpose(0, 1)
        return self.ln_post(x[:, 0]) @ self.proj


class Clip(nn.Module):
    """CLIP with both towers under the OpenAI names (visual=None: text only)."""

    def __init__(self, w, layers, heads, embed, vocab=49408, context=77, visual=None):
        super().__init__()
        self.context = context
        self.positional_embedding = nn.Parameter(torch.zeros(context, w))
        self.text_projection = nn.Parameter(torch.zeros(w, embed))
        self.logit_scale = nn.Parameter(torch.tensor(math.log(1 / 0.07)))
        if visual is not None:
            self.visual = ClipVisual(*visual, embed=embed)
        self.transformer = ClipTransformer(w, layers, heads)
        self.token_embedding = nn.Embedding(vocab, w)
        self.ln_final = nn.LayerNorm(w)
        # The real archives carry these three as extra state entries (dropped by build_model).
        self.register_buffer("input_resolution", torch.tensor(visual[4] if visual else 224))
        self.register_buffer("context_length", torch.tensor(context))
        self.register_buffer("vocab_size", torch.tensor(vocab))
        mask = torch.full((context, context), float("-inf")).triu(1)
        self.register_buffer("attn_mask", mask, persistent=False)

    def encode_text(self, tokens):
        x = self.token_embedding(tokens) + self.positional_embedding[None]
        x = self.transformer(x.transpose(0, 1), self.attn_mask).transpose(0, 1)
        x = self.ln_final(x)
        eot = tokens.argmax(dim=-1)
        return x[torch.arange(x.shape[0]), eot] @ self.text_projection

    def encode_image(self, img):
        return self.visual(img)

    def forward(self, tokens, img):
        return self.encode_text(tokens), self.encode_image(img)


def clip_to_hf(sd):
    """OpenAI names -> HF CLIPModel names (the test's own inverse of the documented table)."""
    hf = OrderedDict()
    for k, v in sd.items():
        v = v.detach().clone() if isinstance(v, torch.Tensor) else v
        if k in ("input_resolution", "context_length", "vocab_size"):
            continue
        if k == "logit_scale":
            hf[k] = v
            continue
        if k.startswith("visual."):
            side, rest = "vision_model", k[len("visual."):]
        else:
            side, rest = "text_model", k
        if rest.startswith("transformer.resblocks."):
            i, sub = rest[len("transformer.resblocks."):].split(".", 1)
            p = "%s.encoder.layers.%s." % (side, i)
            if sub.startswith("attn.in_proj_"):
                kind = sub[len("attn.in_proj_"):]
                for j, n in enumerate(("q", "k", "v")):
                    hf[p + "self_attn.%s_proj.%s" % (n, kind)] = v.chunk(3, dim=0)[j].clone()
                continue
            sub = (sub.replace("attn.out_proj", "self_attn.out_proj").replace("ln_1", "layer_norm1")
                   .replace("ln_2", "layer_norm2").replace("mlp.c_fc", "mlp.fc1").replace("mlp.c_proj", "mlp.fc2"))
            hf[p + sub] = v
            continue
        table = {"token_embedding.weight": "text_model.embeddings.token_embedding.weight",
                 "positional_embedding": "text_model.embeddings.position_embedding.weight",
                 "ln_final.weight": "text_model.final_layer_norm.weight",
                 "ln_final.bias": "text_model.final_layer_norm.bias",
                 "class_embedding": "vision_model.embeddings.class_embedding",
                 "conv1.weight": "vision_model.embeddings.patch_embedding.weight",
                 "ln_pre.weight": "vision_model.pre_layrnorm.weight", "ln_pre.bias": "vision_model.pre_layrnorm.bias",
                 "ln_post.weight": "vision_model.post_layernorm.weight",
                 "ln_post.bias": "vision_model.post_layernorm.bias"}
        if side == "vision_model" and rest == "positional_embedding":
            hf["vision_model.embeddings.position_embedding.weight"] = v
        elif rest == "text_projection":
            hf["text_projection.weight"] = v.t().contiguous()
        elif side == "vision_model" and rest == "proj":
            hf["visual_projection.weight"] = v.t().contiguous()
        else:
            hf[table[rest]] = v
    return hf


# ---------------------------------------------------------------------------------------------
# fxia22 PointNetDenseCls(k, feature_transform=False) (pointnet/model.py)

class STN3d(nn.Module):
    def __init__(self):
        super().__init__()
        self.conv1 = nn.Conv1d(3, 64, 1)
        self.conv2 = nn.Conv1d(64, 128, 1)
        self.conv3 = nn.Conv1d(128, 1024, 1)
        self.fc1 = nn.Linear(1024, 512)
        self.fc2 = nn.Linear(512, 256)
        self.fc3 = nn.Linear(256, 9)
        self.bn1 = nn.BatchNorm1d(64)
        self.bn2 = nn.BatchNorm1d(128)
        self.bn3 = nn.BatchNorm1d(1024)
        self.bn4 = nn.BatchNorm1d(512)
        self.bn5 = nn.BatchNorm1d(256)

    def forward(self, x):
        x = F.relu(self.bn1(self.conv1(x)))
        x = F.relu(self.bn2(self.conv2(x)))
        x = F.relu(self.bn3(self.conv3(x)))
        x = torch.max(x, 2, keepdim=True)[0].view(-1, 1024)
        x = F.relu(self.bn4(self.fc1(x)))
        x = F.relu(self.bn5(self.fc2(x)))
        x = self.fc3(x) + torch.eye(3).view(1, 9)
        return x.view(-1, 3, 3)


class PointNetFeat(nn.Module):
    def __init__(self):
        super().__init__()
        self.stn = STN3d()
        self.conv1 = nn.Conv1d(3, 64, 1)
        self.conv2 = nn.Conv1d(64, 128, 1)
        self.conv3 = nn.Conv1d(128, 1024, 1)
        self.bn1 = nn.BatchNorm1d(64)
        self.bn2 = nn.BatchNorm1d(128)
        self.bn3 = nn.BatchNorm1d(1024)

    def forward(self, x):
        n = x.shape[2]
        trans = self.stn(x)
        x = torch.bmm(x.transpose(2, 1), trans).transpose(2, 1)
        x = F.relu(self.bn1(self.conv1(x)))
        pointfeat = x
        x = F.relu(self.bn2(self.conv2(x)))
        x = self.bn3(self.conv3(x))  # no ReLU
        x = torch.max(x, 2, keepdim=True)[0].view(-1, 1024, 1).repeat(1, 1, n)
        return torch.cat([x, pointfeat], 1), trans


class PointNetDenseCls(nn.Module):
    def __init__(self, k):
        super().__init__()
        self.k = k
        self.feat = PointNetFeat()
        self.conv1 = nn.Conv1d(1088, 512, 1)
        self.conv2 = nn.Conv1d(512, 256, 1)
        self.conv3 = nn.Conv1d(256, 128, 1)
        self.conv4 = nn.Conv1d(128, k, 1)
        self.bn1 = nn.BatchNorm1d(512)
        self.bn2 = nn.BatchNorm1d(256)
        self.bn3 = nn.BatchNorm1d(128)

    def forward(self, x):
        x, trans = self.feat(x)
        x = F.relu(self.bn1(self.conv1(x)))
        x = F.relu(self.bn2(self.conv2(x)))
        x = F.relu(self.bn3(self.conv3(x)))
        x = self.conv4(x).transpose(2, 1).contiguous()
        return F.log_softmax(x, dim=-1), trans


# ---------------------------------------------------------------------------------------------
# ShapeTalk classifier (changeit3d models/pointcloud_classifier.py PointcloudClassifier layout)

class PointNetEncoder(nn.Module):
    def __init__(self, dims=(64, 64, 128, 128, 1024)):
        super().__init__()
        layers, cin = [], 3
        for c in dims:
            layers += [nn.Conv1d(cin, c, 1), nn.BatchNorm1d(c), nn.ReLU()]
            cin = c
        self.pre_pooling_feature = nn.Sequential(*layers)

    def forward(self, x):
        return self.pre_pooling_feature(x).max(dim=2)[0]


class PointcloudClassifier(nn.Module):
    def __init__(self, n_classes):
        super().__init__()
        self.encoder = PointNetEncoder()
        self.decoder = nn.Sequential(nn.Linear(1024, 512, bias=False), nn.BatchNorm1d(512), nn.ReLU(),
                                     nn.Linear(512, 256, bias=False), nn.BatchNorm1d(256), nn.ReLU(),
                                     nn.Dropout(0.2), nn.Linear(256, n_classes))

    def forward(self, batch):
        return {"class_logits": self.decoder(self.encoder(batch["pointcloud"]))}

    def features(self, x):
        f = self.encoder(x)
        fc1 = self.decoder[0](f)
        fc2 = self.decoder[3](self.decoder[2](self.decoder[1](fc1)))
        return f, fc1, fc2
