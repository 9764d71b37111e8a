"""ACT: action chunking with transformers (Zhao et al. 2023), and ACT+AP (visual tokens = MSA attention points).

    model = ACT(ACTConfig())                          # or ACTConfig(variant="act_ap", num_points=6, ...)
    out = model(left, right, state, actions, is_pad)  # training: CVAE posterior, returns ACTOutput
    chunk = model.predict(left, right, state)         # run time: z = 0, (B, K, D)

Shapes: left, right (B, 3, H, W) float in [0, 1]; state (B, D) normalized R_t; actions (B, K, D)
normalized targets R_{t+1..t+K}; is_pad (B, K) bool, True where the episode had ended (those
targets are masked out of the loss and of the CVAE encoder's attention).

The network (DETR-style, post-norm, ReLU, dropout 0.1):
  CVAE encoder (training only): tokens [CLS, proj(state), proj(a_1..a_K)] + fixed sinusoidal
      positions → n_vae_encoder_layers → CLS → Linear → (μ, log σ²) of the latent z (latent_dim).
  encoder: tokens [proj(z), proj(state), visual tokens] with positions added to queries and keys in
      every layer → n_encoder_layers.
      act:    ResNet-18 per camera (one backbone, shared) → 1×1 conv to d_model → one token per
              feature-map cell, 2-D sinusoidal positions; left then right.
      act_ap: the frozen MSA encoder of a trained MSARNN (msarnn.attention) gives N points per eye;
              each point (row, col) is a token Linear(2 → d_model) with a learned position per
              (eye, point): 2N tokens. The MSA is not trained further (the paper's "pre-trained
              MSA module"; end-to-end training did not give stable points there).
  decoder: K learned queries attend to themselves and the encoder memory → n_decoder_layers →
      LayerNorm → Linear(d_model → D): the chunk Â (B, K, D).
Loss: L1(Â, A) over the valid targets + kl_weight · KL(q(z | s, A) ‖ N(0, I)) (summed over latent
dimensions, averaged over the batch).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from msarnn.baselines.config import ACTConfig
from msarnn.baselines.resnet import ResNet18


@dataclass
class ACTOutput:
    actions: torch.Tensor        # (B, K, D) predicted chunk, normalized
    mu: torch.Tensor | None      # (B, latent) posterior mean (training), else None
    logvar: torch.Tensor | None  # (B, latent)


def sinusoid_1d(n: int, dim: int) -> torch.Tensor:
    """(n, dim) fixed sinusoidal position table (Vaswani et al. 2017)."""
    pos = torch.arange(n, dtype=torch.float32)[:, None]
    freq = torch.exp(torch.arange(0, dim, 2, dtype=torch.float32) * (-math.log(10000.0) / dim))
    table = torch.zeros(n, dim)
    table[:, 0::2] = torch.sin(pos * freq)
    table[:, 1::2] = torch.cos(pos * freq)[:, : dim // 2]
    return table


def sinusoid_2d(h: int, w: int, dim: int) -> torch.Tensor:
    """(h·w, dim): half the channels encode the row, half the column (DETR's sine embedding)."""
    half = dim // 2
    rows = sinusoid_1d(h, half)[:, None, :].expand(h, w, half)
    cols = sinusoid_1d(w, dim - half)[None, :, :].expand(h, w, dim - half)
    return torch.cat([rows, cols], -1).reshape(h * w, dim)


class EncoderLayer(nn.Module):
    def __init__(self, d: int, heads: int, ff: int, dropout: float):
        super().__init__()
        self.attn = nn.MultiheadAttention(d, heads, dropout=dropout, batch_first=True)
        self.ff = nn.Sequential(nn.Linear(d, ff), nn.ReLU(), nn.Dropout(dropout), nn.Linear(ff, d))
        self.norm1, self.norm2 = nn.LayerNorm(d), nn.LayerNorm(d)
        self.drop1, self.drop2 = nn.Dropout(dropout), nn.Dropout(dropout)

    def forward(self, x, pos, pad=None):
        q = x + pos
        x = self.norm1(x + self.drop1(self.attn(q, q, x, key_padding_mask=pad, need_weights=False)[0]))
        return self.norm2(x + self.drop2(self.ff(x)))


class DecoderLayer(nn.Module):
    def __init__(self, d: int, heads: int, ff: int, dropout: float):
        super().__init__()
        self.self_attn = nn.MultiheadAttention(d, heads, dropout=dropout, batch_first=True)
        self.cross_attn = nn.MultiheadAttention(d, heads, dropout=dropout, batch_first=True)
        self.ff = nn.Sequential(nn.Linear(d, ff), nn.ReLU(), nn.Dropout(dropout), nn.Linear(ff, d))
        self.norm1, self.norm2, self.norm3 = nn.LayerNorm(d), nn.LayerNorm(d), nn.LayerNorm(d)
        self.drop1, self.drop2, self.drop3 = nn.Dropout(dropout), nn.Dropout(dropout), nn.Dropout(dropout)

    def forward(self, x, qpos, memory, mpos):
        q = x + qpos
        x = self.norm1(x + self.drop1(self.self_attn(q, q, x, need_weights=False)[0]))
        x = self.norm2(x + self.drop2(self.cross_attn(x + qpos, memory + mpos, memory, need_weights=False)[0]))
        return self.norm3(x + self.drop3(self.ff(x)))


def build_msa_encoder(cfg: ACTConfig) -> nn.Module:
    """The MSA encoder architecture an ACT+AP checkpoint carries (weights from an MSARNN checkpoint)."""
    from msarnn.config import ModelConfig
    from msarnn.model import build_encoder

    return build_encoder(ModelConfig(variant="msa", image_height=cfg.image_height, image_width=cfg.image_width,
                                     num_points=cfg.num_points, channels=tuple(cfg.ap_channels),
                                     strides=tuple(cfg.ap_strides), padding=cfg.ap_padding,
                                     temperature=cfg.ap_temperature, motor_dim=cfg.motor_dim))


class ACT(nn.Module):
    def __init__(self, cfg: ACTConfig):
        super().__init__()
        self.config = cfg
        d, k = cfg.d_model, cfg.chunk_size
        layer = lambda: EncoderLayer(d, cfg.n_heads, cfg.dim_feedforward, cfg.dropout)  # noqa: E731
        # CVAE encoder
        self.vae_cls = nn.Embedding(1, d)
        self.vae_state = nn.Linear(cfg.motor_dim, d)
        self.vae_action = nn.Linear(cfg.motor_dim, d)
        self.vae_layers = nn.ModuleList(layer() for _ in range(cfg.n_vae_encoder_layers))
        self.vae_out = nn.Linear(d, 2 * cfg.latent_dim)
        self.register_buffer("vae_pos", sinusoid_1d(k + 2, d)[None], persistent=False)
        # encoder inputs
        self.latent_in = nn.Linear(cfg.latent_dim, d)
        self.state_in = nn.Linear(cfg.motor_dim, d)
        self.token_pos = nn.Embedding(2, d)  # positions of the latent and state tokens
        self.bf16 = False
        if cfg.variant == "act_ap":
            self.msa = build_msa_encoder(cfg).eval().requires_grad_(False)
            self.point_in = nn.Linear(2, d)
            self.point_pos = nn.Embedding(2 * cfg.num_points, d)
        else:
            self.backbone = ResNet18(cfg.backbone_width, "batch", cfg.stem_stride)
            self.feature_in = nn.Conv2d(self.backbone.out_channels, d, 1)
            s = 8 if cfg.stem_stride == 1 else 32
            fh, fw = math.ceil(cfg.image_height / s), math.ceil(cfg.image_width / s)
            self.register_buffer("image_pos", sinusoid_2d(fh, fw, d), persistent=False)
        self.encoder_layers = nn.ModuleList(layer() for _ in range(cfg.n_encoder_layers))
        self.queries = nn.Embedding(k, d)
        self.decoder_layers = nn.ModuleList(DecoderLayer(d, cfg.n_heads, cfg.dim_feedforward, cfg.dropout)
                                            for _ in range(cfg.n_decoder_layers))
        self.decoder_norm = nn.LayerNorm(d)
        self.action_head = nn.Linear(d, cfg.motor_dim)

    def train(self, mode: bool = True):
        super().train(mode)
        if self.config.variant == "act_ap":
            self.msa.eval()  # frozen: BatchNorm keeps the MSARNN's running statistics
        return self

    def set_bf16(self, enabled: bool) -> None:
        """bf16 autocast for the ResNet backbone (CPU, AMX); ACT+AP's frozen MSA follows its own `ap_bf16`."""
        self.bf16 = bool(enabled)

    def load_msa_encoder(self, state: dict[str, torch.Tensor]) -> None:
        """Copy the encoder weights of an MSARNN state_dict (keys "encoder.*") into the frozen MSA."""
        self.msa.load_state_dict({k[len("encoder."):]: v for k, v in state.items() if k.startswith("encoder.")})

    def attention_points(self, left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
        """act_ap: (B, 3, H, W) ×2 → (B, 2N, 2) points (row, col) in [0, 1], left then right; no gradient."""
        with torch.no_grad():
            self.msa.bf16 = bool(self.config.ap_bf16)
            points = self.msa(torch.cat([left, right], 0))
        b = left.shape[0]
        return torch.cat([points[:b], points[b:]], 1)

    def visual_tokens(self, left: torch.Tensor, right: torch.Tensor, points: torch.Tensor | None = None):
        """→ tokens (B, S, d), positions (1 or B, S, d). act_ap may pass precomputed `points` (B, 2N, 2)."""
        if self.config.variant == "act_ap":
            if points is None:
                points = self.attention_points(left, right)
            return self.point_in(points), self.point_pos.weight[None]
        b = left.shape[0]
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.bf16 and left.device.type == "cpu"):
            fmap = self.backbone(torch.cat([left, right], 0))
        tokens = self.feature_in(fmap.float()).flatten(2).transpose(1, 2)     # (2B, h·w, d)
        tokens = torch.cat([tokens[:b], tokens[b:]], 1)                       # (B, 2·h·w, d)
        pos = torch.cat([self.image_pos, self.image_pos], 0)[None]
        return tokens, pos

    def encode_latent(self, state: torch.Tensor, actions: torch.Tensor, is_pad: torch.Tensor):
        b = state.shape[0]
        x = torch.cat([self.vae_cls.weight[None].expand(b, -1, -1), self.vae_state(state)[:, None],
                       self.vae_action(actions)], 1)
        pad = torch.cat([torch.zeros(b, 2, dtype=torch.bool, device=state.device), is_pad], 1)
        for lay in self.vae_layers:
            x = lay(x, self.vae_pos, pad)
        mu, logvar = self.vae_out(x[:, 0]).chunk(2, -1)
        return mu, logvar

    def decode(self, z: torch.Tensor, state: torch.Tensor, left, right, points=None) -> torch.Tensor:
        b = state.shape[0]
        vis, vis_pos = self.visual_tokens(left, right, points)
        x = torch.cat([self.latent_in(z)[:, None], self.state_in(state)[:, None], vis], 1)
        pos = torch.cat([self.token_pos.weight[None].expand(b, -1, -1), vis_pos.expand(b, -1, -1)], 1)
        for lay in self.encoder_layers:
            x = lay(x, pos)
        qpos = self.queries.weight[None].expand(b, -1, -1)
        y = torch.zeros_like(qpos)
        for lay in self.decoder_layers:
            y = lay(y, qpos, x, pos)
        return self.action_head(self.decoder_norm(y))

    def forward(self, left, right, state, actions, is_pad, points=None, generator=None) -> ACTOutput:
        mu, logvar = self.encode_latent(state, actions, is_pad)
        eps = torch.randn(mu.shape, generator=generator, device=mu.device) if generator is not None else torch.randn_like(mu)
        z = mu + torch.exp(0.5 * logvar) * eps
        return ACTOutput(self.decode(z, state, left, right, points), mu, logvar)

    def predict(self, left, right, state, points=None) -> torch.Tensor:
        """Run time: the prior's mean z = 0 → chunk (B, K, D), normalized."""
        z = torch.zeros(state.shape[0], self.config.latent_dim, device=state.device)
        return self.decode(z, state, left, right, points)


def act_loss(out: ACTOutput, actions: torch.Tensor, is_pad: torch.Tensor, kl_weight: float) -> dict[str, torch.Tensor]:
    """{"total", "l1", "kl"}: L1 over valid targets + kl_weight · KL (see the module docstring)."""
    valid = (~is_pad).unsqueeze(-1).to(actions.dtype)
    l1 = (F.l1_loss(out.actions, actions, reduction="none") * valid).sum() / (valid.sum() * actions.shape[-1]).clamp_min(1)
    if out.mu is None:
        kl = torch.zeros((), device=actions.device)
    else:
        kl = (-0.5 * (1 + out.logvar - out.mu.pow(2) - out.logvar.exp())).sum(-1).mean()
    return {"total": l1 + kl_weight * kl, "l1": l1, "kl": kl}
