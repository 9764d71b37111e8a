"""The noise schedule of Diffusion Policy: DDPM forward noising in training, DDIM sampling at run time.

    sched = NoiseSchedule(num_train_timesteps=100)              # squaredcos_cap_v2 betas
    noisy = sched.add_noise(x0, noise, t)                       # x0, noise (B, T, D); t (B,) long in [0, 100)
    x0 = sched.ddim_sample(eps_fn, shape=(B, T, D), steps=10, generator=g, clip=5.0)

The model predicts the noise ε (epsilon prediction). Forward process (Ho et al. 2020):
    x_t = sqrt(ᾱ_t) x_0 + sqrt(1 − ᾱ_t) ε,   ᾱ_t = Π_{s≤t} (1 − β_s)
with the cosine schedule of Nichol & Dhariwal 2021 (ᾱ(t) = cos²((t/T + 0.008)/1.008 · π/2), β
capped at 0.999). DDIM (Song et al. 2021, η = 0, deterministic given the initial noise) walks
`steps` evenly spaced timesteps down from T−1:
    x̂_0 = (x_t − sqrt(1 − ᾱ_t) ε̂) / sqrt(ᾱ_t)   (clamped to ±clip when clip > 0)
    x_{t'} = sqrt(ᾱ_{t'}) x̂_0 + sqrt(1 − ᾱ_{t'}) ε̂,   ᾱ of the step after the last = 1.
"""
from __future__ import annotations

import math
from typing import Callable

import torch


def cosine_betas(num_timesteps: int, max_beta: float = 0.999) -> torch.Tensor:
    def abar(t: float) -> float:
        return math.cos((t + 0.008) / 1.008 * math.pi / 2) ** 2

    return torch.tensor([min(1 - abar((i + 1) / num_timesteps) / abar(i / num_timesteps), max_beta)
                         for i in range(num_timesteps)], dtype=torch.float64)


class NoiseSchedule:
    def __init__(self, num_train_timesteps: int = 100):
        self.num_train_timesteps = num_train_timesteps
        self.alphas_cumprod = torch.cumprod(1.0 - cosine_betas(num_train_timesteps), 0)  # (T,) float64

    def add_noise(self, x0: torch.Tensor, noise: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        a = self.alphas_cumprod.to(x0.device)[t].to(x0.dtype).view(-1, *([1] * (x0.ndim - 1)))
        return a.sqrt() * x0 + (1 - a).sqrt() * noise

    def ddim_timesteps(self, steps: int) -> list[int]:
        """Descending timesteps, `steps` of them, evenly spaced (DDIM's "leading" spacing)."""
        ratio = self.num_train_timesteps // steps
        return [i * ratio for i in range(steps)][::-1]

    @torch.no_grad()
    def ddim_sample(self, eps_fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor], shape: tuple[int, ...],
                    steps: int, generator: torch.Generator | None = None, clip: float = 0.0,
                    device: torch.device | str = "cpu") -> torch.Tensor:
        """eps_fn(x_t (B, ...), t (B,) long) → ε̂ of the same shape. Returns x̂_0 of `shape`."""
        x = torch.randn(shape, generator=generator, device="cpu").to(device)
        ts = self.ddim_timesteps(steps)
        ac = self.alphas_cumprod
        for i, t in enumerate(ts):
            eps = eps_fn(x, torch.full((shape[0],), t, dtype=torch.long, device=device)).float()
            a_t = float(ac[t])
            a_next = float(ac[ts[i + 1]]) if i + 1 < len(ts) else 1.0
            x0 = (x - math.sqrt(1 - a_t) * eps) / math.sqrt(a_t)
            if clip > 0:
                x0 = x0.clamp(-clip, clip)
            x = math.sqrt(a_next) * x0 + math.sqrt(1 - a_next) * eps
        return x
