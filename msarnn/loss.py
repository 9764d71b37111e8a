"""The training loss L = L_j + α·L_p (paper eq. 6-8) and the α schedule.

    terms = msarnn_loss(out, motor, mask, alpha=alpha_at(step, cfg.optim))
    terms.total.backward()

Shapes: `out` is msarnn.model.SequenceOutput over T steps (B, T, ...); `motor` (B, T, D) the
normalized observed R_t; `mask` (B, T) bool, True where step t holds data (sequences shorter
than the batch's longest are padded at the end), or None for all valid.

    L_j = mean_{b,t,d} (R̂_{t+1} − R_{t+1})²  +  w_s · mean_{b,t,d} (R̂_{t+1} − R̂_t)²      w_s = 0.1
    L_p = mean_{b,t,n,xy} (P̂^left_{t+1} − P^left_{t+1})² + mean (P̂^right_{t+1} − P^right_{t+1})²

P_{t+1} are the points the encoder extracts from the images at t+1 in the same forward pass:
the "temporally bidirectional" loss. No stop-gradient: L_p moves the predictions towards the
extracted points and the extracted points towards the predictions.

Choices: the smoothing term compares consecutive *predictions* (R̂_{t+1} vs R̂_t, so T−2 pairs per
sequence; R̂_0 does not exist); L_p sums the left and right means (the paper's eq. 8 sums the two
squared errors under one 1/m); means run over valid steps only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from msarnn.config import OptimConfig
from msarnn.model import SequenceOutput


@dataclass
class LossTerms:
    total: torch.Tensor    # scalar, what is back-propagated
    motor: torch.Tensor    # MSE(R̂_{t+1}, R_{t+1}), normalized units
    smooth: torch.Tensor   # MSE(R̂_{t+1}, R̂_t)
    points: torch.Tensor   # L_p
    joint: torch.Tensor    # L_j = motor + w_s·smooth


def alpha_at(step: int, optim: OptimConfig) -> float:
    """α for step `step`: geometric ramp alpha_start → alpha_end over alpha_ramp_fraction·steps, then held."""
    ramp = optim.alpha_ramp_fraction * optim.steps
    if ramp <= 0 or step >= ramp:
        return optim.alpha_end
    frac = max(step, 0) / ramp
    return float(math.exp(math.log(optim.alpha_start) + frac * (math.log(optim.alpha_end) - math.log(optim.alpha_start))))


def _masked_mean(sq: torch.Tensor, valid: torch.Tensor | None) -> torch.Tensor:
    """sq (B, T', ...) squared errors; valid (B, T') bool or None → mean over valid entries."""
    if valid is None:
        return sq.mean()
    w = valid.to(sq.dtype).reshape(*valid.shape, *([1] * (sq.ndim - 2)))
    per_step = sq[0, 0].numel()
    return (sq * w).sum() / (w.sum() * per_step).clamp_min(1.0)


def msarnn_loss(out: SequenceOutput, motor: torch.Tensor, mask: torch.Tensor | None = None,
                alpha: float = 0.1, smooth_weight: float = 0.1) -> LossTerms:
    t = motor.shape[1]
    if t < 2:
        raise ValueError(f"the loss needs at least 2 time steps, got T={t}")
    pair_valid = None if mask is None else mask[:, 1:]              # target t+1 exists
    motor_mse = _masked_mean((out.pred_motor[:, :-1] - motor[:, 1:]) ** 2, pair_valid)
    if t >= 3:
        smooth_valid = None if mask is None else mask[:, 2:]
        smooth = _masked_mean((out.pred_motor[:, 1:-1] - out.pred_motor[:, :-2]) ** 2, smooth_valid)
    else:
        smooth = motor_mse.new_zeros(())
    lp = (_masked_mean((out.pred_left[:, :-1] - out.points_left[:, 1:]) ** 2, pair_valid)
          + _masked_mean((out.pred_right[:, :-1] - out.points_right[:, 1:]) ** 2, pair_valid))
    joint = motor_mse + smooth_weight * smooth
    return LossTerms(total=joint + alpha * lp, motor=motor_mse, smooth=smooth, points=lp, joint=joint)
