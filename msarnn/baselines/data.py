"""Episodes → chunk samples for the baselines: observations at t (and before), the targets after t.

    sampler = ChunkSampler(data, train_idx, normalizer, batch_size=8, n_obs=1, horizon=100, first_offset=0)
    batch = sampler.batch(step)         # the same batch for the same (seed, step), always

A sample is one time step t of one episode e (uniform over all (e, t) with t < T_e − 1):
    left, right  (B, T_o, 3, H, W) float [0, 1]: the images at t−T_o+1 … t (clamped at 0: the first
                 observation repeats before the episode's start, as Diffusion Policy pads)
    state        (B, T_o, D) normalized R at the same steps
    actions      (B, T_p, D) normalized targets a_s = R_{s+1} for s = t + first_offset … (T_p of them);
                 beyond the episode's end the last state repeats
    is_pad       (B, T_p) bool, True for those repeated targets (ACT masks them out of its loss)
    points       (B, T_o, 2N, 2) or None: precomputed attention points (ACT+AP), same steps as the images
ACT uses T_o = 1, first_offset = 0 (targets R_{t+1} … R_{t+K}); Diffusion Policy uses T_o = 2 and
first_offset = 1 − T_o = −1, so the sequence starts at the oldest observation (a_{t−1} = R_t, …).

Targets: the next motor state R_{t+1} is what every policy in this project commands (MSARNN
predicts it, the servo tracks it), so an "action" here is that target, in the odometry frame when the
normalizer's base_frame is "start" (msarnn.data.to_start_frame is applied before).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch

from msarnn.data import EpisodeData, MotorNormalizer


@dataclass
class ChunkBatch:
    left: torch.Tensor       # (B, T_o, 3, H, W)
    right: torch.Tensor      # (B, T_o, 3, H, W)
    state: torch.Tensor      # (B, T_o, D)
    actions: torch.Tensor    # (B, T_p, D)
    is_pad: torch.Tensor     # (B, T_p) bool
    points: torch.Tensor | None = None  # (B, T_o, 2N, 2)

    def to(self, device) -> "ChunkBatch":
        return ChunkBatch(*(None if x is None else x.to(device) for x in
                            (self.left, self.right, self.state, self.actions, self.is_pad, self.points)))


class ChunkSampler:
    """Deterministic batches: `batch(step)` depends only on (seed, step) and the data."""

    def __init__(self, data: EpisodeData, indices: Sequence[int], normalizer: MotorNormalizer, batch_size: int,
                 n_obs: int, horizon: int, first_offset: int, seed: int = 0,
                 points: dict[int, torch.Tensor] | None = None):
        if not indices:
            raise ValueError("the sampler needs at least one episode")
        self.data, self.batch_size, self.seed = data, batch_size, seed
        self.n_obs, self.horizon, self.first_offset = n_obs, horizon, first_offset
        self.motor = {i: torch.from_numpy(normalizer.normalize(data.motor[i])) for i in indices}
        self.points = points
        # every (episode, t) with at least one target after t
        self.items = np.array([(e, t) for e in indices for t in range(data.motor[e].shape[0] - 1)], dtype=np.int64)

    def __len__(self) -> int:
        return len(self.items)

    def sample(self, e: int, t: int) -> tuple:
        T = self.data.motor[e].shape[0]
        obs = np.clip(np.arange(t - self.n_obs + 1, t + 1), 0, T - 1)
        idx = np.arange(t + self.first_offset, t + self.first_offset + self.horizon) + 1  # a_s = R_{s+1}
        is_pad = torch.from_numpy(idx > T - 1)
        idx = np.clip(idx, 0, T - 1)
        frames = self.data.images[e][torch.from_numpy(obs)].float().div_(255.0)  # (T_o, 2, 3, H, W)
        pts = None if self.points is None else self.points[e][torch.from_numpy(obs)]
        m = self.motor[e]
        return frames, m[torch.from_numpy(obs)], m[torch.from_numpy(idx)], is_pad, pts

    def collate(self, pairs) -> ChunkBatch:
        items = [self.sample(int(e), int(t)) for e, t in pairs]
        frames = torch.stack([it[0] for it in items])
        pts = None if self.points is None else torch.stack([it[4] for it in items])
        return ChunkBatch(frames[:, :, 0], frames[:, :, 1], torch.stack([it[1] for it in items]),
                          torch.stack([it[2] for it in items]), torch.stack([it[3] for it in items]), pts)

    def batch(self, step: int) -> ChunkBatch:
        rng = np.random.default_rng([self.seed, 17, step])
        return self.collate(self.items[rng.integers(0, len(self.items), size=self.batch_size)])

    def epochs(self, steps: int) -> float:
        return steps * self.batch_size / len(self.items)


def fixed_batches(sampler: ChunkSampler, count: int, batch_size: int, seed: int = 0):
    """`count` batches of validation samples, the same every call (evenly strided over (e, t))."""
    n = len(sampler)
    picks = np.linspace(0, n - 1, min(n, count * batch_size)).astype(np.int64)
    for s in range(0, len(picks), batch_size):
        yield sampler.collate(sampler.items[picks[s:s + batch_size]])
