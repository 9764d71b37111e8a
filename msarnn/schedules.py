"""The learning-rate schedule every trainer here uses: linear warm-up, then cosine decay.

Stage 1 (`msarnn.train.lr_at`, also the baselines'), stage 2 (`msarnn.stage2.lr2_at`) and stage 3
(`msarnn.train.lr3_at`) read their own config sections and call this one function."""
from __future__ import annotations

import math


def warmup_cosine(k: int, steps: int, lr: float, warmup_steps: int, lr_min_ratio: float) -> float:
    """The learning rate at update k (0-based) of `steps`: linear warm-up over `warmup_steps`, then
    cosine from `lr` to lr_min_ratio·lr at the last update."""
    if warmup_steps and k < warmup_steps:
        return lr * (k + 1) / warmup_steps
    frac = min(1.0, (k - warmup_steps) / max(1, steps - warmup_steps))
    return lr * (lr_min_ratio + (1 - lr_min_ratio) * 0.5 * (1 + math.cos(math.pi * frac)))
