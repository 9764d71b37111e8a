"""The conditional 1-D U-Net of Diffusion Policy (CNN variant; Chi et al. 2023 after Janner et al. 2022).

    net = ConditionalUnet1D(action_dim=13, cond_dim=282, down_dims=(32, 64, 128), step_embed_dim=64)
    eps = net(x, t, cond)     # x (B, T_p, D) noisy action sequence; t (B,) long timesteps; cond (B, cond_dim)
                              # → (B, T_p, D) predicted noise

Layout (channels-first inside, time as the 1-D axis):
  step embedding: sinusoidal(t) → Linear(e, 4e) → Mish → Linear(4e, e); the condition of every block
      is [step embedding, cond] (the observation features enter as a global condition).
  residual block: Conv1d(k)-GroupNorm-Mish, FiLM (Mish → Linear(cond → 2C): per-channel scale and
      bias applied after the first conv), Conv1d(k)-GroupNorm-Mish, plus a 1×1 conv shortcut when
      the channel count changes.
  down path: per level two residual blocks, then a stride-2 conv (not after the last level);
  middle: two residual blocks at the widest level;
  up path: per level but the first (the skip of the same level concatenated, deepest first) two
      residual blocks, then a stride-2 transposed conv (the first level's skip is not used);
  head: Conv1d(k)-GroupNorm-Mish and a 1×1 conv to D.
T_p must be divisible by 2^(levels−1).
"""
from __future__ import annotations

import math

import torch
from torch import nn


def step_embedding(t: torch.Tensor, dim: int) -> torch.Tensor:
    """(B,) timesteps → (B, dim) sinusoidal features."""
    half = dim // 2
    freq = torch.exp(-math.log(10000.0) * torch.arange(half, device=t.device, dtype=torch.float32) / max(half - 1, 1))
    arg = t.float()[:, None] * freq[None]
    return torch.cat([arg.sin(), arg.cos()], -1)


class ConvBlock(nn.Sequential):
    def __init__(self, c_in: int, c_out: int, k: int, groups: int):
        super().__init__(nn.Conv1d(c_in, c_out, k, padding=k // 2), nn.GroupNorm(groups, c_out), nn.Mish())


class ResBlock(nn.Module):
    def __init__(self, c_in: int, c_out: int, cond_dim: int, k: int, groups: int):
        super().__init__()
        self.block1, self.block2 = ConvBlock(c_in, c_out, k, groups), ConvBlock(c_out, c_out, k, groups)
        self.film = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * c_out))
        self.skip = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        scale, bias = self.film(cond).unsqueeze(-1).chunk(2, 1)
        y = self.block2(self.block1(x) * scale + bias)
        return y + self.skip(x)


class ConditionalUnet1D(nn.Module):
    def __init__(self, action_dim: int, cond_dim: int, down_dims: tuple[int, ...] = (32, 64, 128),
                 step_embed_dim: int = 64, kernel_size: int = 5, n_groups: int = 8):
        super().__init__()
        e = step_embed_dim
        self.step_dim = e
        self.step_mlp = nn.Sequential(nn.Linear(e, 4 * e), nn.Mish(), nn.Linear(4 * e, e))
        c = e + cond_dim
        dims = [action_dim, *down_dims]
        self.down = nn.ModuleList()
        for i, (a, b) in enumerate(zip(dims[:-1], dims[1:])):
            last = i == len(down_dims) - 1
            self.down.append(nn.ModuleList([ResBlock(a, b, c, kernel_size, n_groups), ResBlock(b, b, c, kernel_size, n_groups),
                                            nn.Conv1d(b, b, 3, 2, 1) if not last else nn.Identity()]))
        top = down_dims[-1]
        self.mid = nn.ModuleList([ResBlock(top, top, c, kernel_size, n_groups), ResBlock(top, top, c, kernel_size, n_groups)])
        self.up = nn.ModuleList()
        for b, a in reversed(list(zip(down_dims[:-1], down_dims[1:]))):  # (a → b): from wide to narrow
            self.up.append(nn.ModuleList([ResBlock(2 * a, b, c, kernel_size, n_groups), ResBlock(b, b, c, kernel_size, n_groups),
                                          nn.ConvTranspose1d(b, b, 4, 2, 1)]))
        self.head = nn.Sequential(ConvBlock(down_dims[0], down_dims[0], kernel_size, n_groups),
                                  nn.Conv1d(down_dims[0], action_dim, 1))

    def forward(self, x: torch.Tensor, t: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        cond = torch.cat([self.step_mlp(step_embedding(t, self.step_dim)), cond], -1)
        h = x.transpose(1, 2)                      # (B, D, T_p)
        skips = []
        for r1, r2, down in self.down:
            h = r2(r1(h, cond), cond)
            skips.append(h)
            h = down(h)
        for r in self.mid:
            h = r(h, cond)
        for r1, r2, up in self.up:
            h = r2(r1(torch.cat([h, skips.pop()], 1), cond), cond)
            h = up(h)
        return self.head(h).transpose(1, 2)
