"""A twin-only training aid for stage 2: the motor LSTM's state must say where the objects are in this episode.

    targets = ObjectTargets.fit(data.keypoints, train_idx)     # per-step statistics of the training episodes
    y, m = targets.episode(data.keypoints[e])                   # (T, F) normalized targets, (T, F) bool mask
    probe = ObjectProbe(motor_hidden, targets.features)         # a linear read-out of h^j
    loss = probe_loss(probe(seq.h_motor), y, m)                 # masked MSE, pred at t+1 against target at t

Why (docs/model.md, "The object probe"; what it measured: "The object's depth", seventh session): on
open_microwave and place_coffee the attention points resolve much of the object's depth
(scripts/point_precision.py) but the generated motion
ignores it — the base stops at the demonstrations' mean distance (scripts/reach_gain.py, forward gain
≈ 0). Under a squared motor error a few centimetres of depth are a small part of the loss, so nothing
makes the recurrent core integrate the points' sub-pixel moves into its state. This term asks for that
directly: a linear probe of the motor LSTM's hidden state h^j (the state the motor head reads) predicts,
at every step, where the task's keypoints are in this episode *compared with the average demonstration
at the same step*.

Features per keypoint k (from keypoints_px (T, 2, K, 2), (row, col) in [0, 1], eye 0 left, 1 right):
    row_k = (row_L + row_R) / 2,   col_k = (col_L + col_R) / 2,   disparity_k = col_L − col_R
— the keypoint's place in the head camera, disparity being its depth (stereo). F = 3K. Each feature is
centred and scaled per step t over the training episodes (mean_t, std_t ≥ STD_FLOOR), so the clock's part
(the approach that every episode shares) is removed and a centimetre of depth weighs as much as the
lateral spread. A feature is masked where the keypoint is off either image or unknown (NaN), and at steps
fewer than MIN_EPISODES training episodes reach.

Timing: h^j after step t has seen the images up to t−1 (msarnn.hlstm: information crosses through the
cells), so its prediction at t is compared with the target of t−1.

Twin-only (keypoints_px), like the keypoint term of stage 1: not the paper's, not available from a real
robot's demonstrations. The probe is a training aid: the online policy never runs it, the checkpoint's
model is the same; its weights travel with the checkpoint (PROBE_FILE) so a stage 2 resumes exactly.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch
from torch import nn

STD_FLOOR = 2e-3     # in image-normalized units: 0.06 px at 32 rows, 0.13 px at 64 columns
MIN_EPISODES = 4     # steps reached by fewer training episodes carry no target
PROBE_FILE = "object_probe.safetensors"


def keypoint_features(kp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """kp (T, 2, K, 2) → features (T, 3K) [row_k, col_k, disparity_k for k ...] and their validity (T, 3K) bool."""
    kp = np.asarray(kp, dtype=np.float64)
    left, right = kp[:, 0], kp[:, 1]                                        # (T, K, 2)
    row = (left[..., 0] + right[..., 0]) / 2
    col = (left[..., 1] + right[..., 1]) / 2
    disparity = left[..., 1] - right[..., 1]
    feats = np.stack([row, col, disparity], axis=-1)                        # (T, K, 3)
    seen = np.all(np.isfinite(kp) & (kp >= 0.0) & (kp <= 1.0), axis=(1, 3))  # (T, K): on both images
    valid = np.repeat(seen[..., None], 3, axis=-1)
    t = kp.shape[0]
    return np.where(valid, feats, 0.0).reshape(t, -1), valid.reshape(t, -1)


@dataclass
class ObjectTargets:
    """Per-step statistics of the keypoint features over the training episodes: mean and spread (their std),
    (T_max, F), and the number of episodes with a valid value, count (T_max, F)."""

    mean: np.ndarray
    spread: np.ndarray
    count: np.ndarray

    @property
    def std(self) -> np.ndarray:
        """(T_max, F) the targets' scale: the spread, at least STD_FLOOR."""
        return np.maximum(self.spread, STD_FLOOR)

    @property
    def features(self) -> int:
        return self.mean.shape[1]

    @classmethod
    def fit(cls, keypoints: Sequence[np.ndarray] | None, train_idx: Sequence[int]) -> "ObjectTargets":
        if keypoints is None:
            raise ValueError("the object probe needs keypoints_px in every episode (twin datasets since 2026-12-15)")
        if not train_idx:
            raise ValueError("the object probe needs at least one training episode")
        feats = [keypoint_features(keypoints[i]) for i in train_idx]
        t_max = max(f.shape[0] for f, _ in feats)
        n_f = feats[0][0].shape[1]
        s = np.zeros((t_max, n_f))
        s2 = np.zeros((t_max, n_f))
        n = np.zeros((t_max, n_f))
        for f, v in feats:
            t = f.shape[0]
            s[:t] += np.where(v, f, 0.0)
            s2[:t] += np.where(v, f * f, 0.0)
            n[:t] += v
        mean = s / np.maximum(n, 1)
        spread = np.sqrt(np.maximum(s2 / np.maximum(n, 1) - mean ** 2, 0.0))
        return cls(mean=mean, spread=spread, count=n)

    def episode(self, kp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One episode's keypoints (T, 2, K, 2) → normalized targets (T, F) float32 and mask (T, F) bool."""
        f, v = keypoint_features(kp)
        t = min(f.shape[0], self.mean.shape[0])
        y = np.zeros_like(f, dtype=np.float32)
        m = np.zeros_like(v)
        y[:t] = ((f[:t] - self.mean[:t]) / self.std[:t]).astype(np.float32)
        m[:t] = v[:t] & (self.count[:t] >= MIN_EPISODES)
        return np.where(m, y, 0.0).astype(np.float32), m


class ObjectProbe(nn.Module):
    """A linear read-out of the motor LSTM's hidden state: (B, T, motor_hidden) → (B, T, F)."""

    def __init__(self, motor_hidden: int, features: int) -> None:
        super().__init__()
        self.linear = nn.Linear(motor_hidden, features)

    def forward(self, h_motor: torch.Tensor) -> torch.Tensor:
        return self.linear(h_motor)


def probe_loss(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Masked MSE of pred (B, T, F) at t = 1.. against target (B, T, F) at t − 1 (mask (B, T, F) bool, of the
    target's step). 0 when nothing is valid."""
    p, y, m = pred[:, 1:], target[:, :-1], mask[:, :-1].to(pred.dtype)
    return ((p - y) ** 2 * m).sum() / m.sum().clamp_min(1.0)
