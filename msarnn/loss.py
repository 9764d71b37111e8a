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

Twin-only aid (optional, `optim.keypoint_weight` w_k > 0; not in the paper): with `keypoints`
(B, T, 2, K, 2), the image positions of the task's K keypoints in the (left, right) image at t,

    L_k = mean over valid (b, t, eye, k) of |P^eye_t[k] − keypoint^eye_t[k]|²,     L = L_j + α·L_p + w_k·L_k

ties the first K attention points of each eye to the object (valid: finite, inside the frame, step in
the mask). It is a privileged signal that only the twin provides; a checkpoint trained with it
records the weight in its config and model card.

Action-chunk aid (optional, `optim.chunk_weight` w_c > 0 with `model.chunk_horizon` H > 0; not in the
paper, the action-chunking idea of ACT as a training signal): the chunk head's R̂^c_{t,k} ≈ R_{t+k},

    L_c = mean over valid (b, t, k ≤ H, d) of (R̂^c_{t,k} − R_{t+k})²,                 L = … + w_c·L_c

(valid: step t+k exists in the mask). The next-step target R_{t+1} is mostly the current pose; where
the motion goes over the next H steps depends on where the object is, which at t only the images
tell, so L_c asks the state the policy acts from to carry the plan. The online policy still acts on R̂_{t+1}.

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
    keypoint: torch.Tensor | None = None  # L_k (twin-only aid), None when not computed
    chunk: torch.Tensor | None = None     # L_c (action-chunk aid), None when the model has no chunk head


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


def keypoint_loss(out: SequenceOutput, keypoints: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """L_k (see the module docstring). keypoints (B, T, 2, K, 2), K ≤ N; NaN or off-frame entries are skipped."""
    k = keypoints.shape[3]
    n = out.points_left.shape[2]
    if k > n:
        raise ValueError(f"{k} keypoints but only N={n} attention points per eye")
    pts = torch.stack([out.points_left[:, :, :k], out.points_right[:, :, :k]], dim=2)   # (B, T, 2, K, 2)
    valid = torch.isfinite(keypoints).all(-1) & (keypoints >= 0).all(-1) & (keypoints <= 1).all(-1)  # (B, T, 2, K)
    if mask is not None:
        valid = valid & mask[:, :, None, None]
    target = torch.nan_to_num(keypoints, nan=0.0)
    sq = ((pts - target) ** 2).sum(-1) * valid
    return sq.sum() / valid.sum().clamp_min(1)


def chunk_loss(out: SequenceOutput, motor: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """L_c (see the module docstring): out.pred_chunk (B, T, H, D) against motor (B, T, D) shifted by k = 1..H."""
    chunk = out.pred_chunk
    if chunk is None:
        raise ValueError("chunk_loss needs a model with a chunk head (model.chunk_horizon > 0)")
    t, horizon = motor.shape[1], chunk.shape[2]
    total = motor.new_zeros(())
    count = motor.new_zeros(())
    for k in range(1, min(horizon, t - 1) + 1):
        sq = ((chunk[:, : t - k, k - 1] - motor[:, k:]) ** 2).sum(-1)      # (B, T-k)
        w = torch.ones_like(sq) if mask is None else mask[:, k:].to(sq.dtype)
        total = total + (sq * w).sum()
        count = count + w.sum() * motor.shape[2]
    return total / count.clamp_min(1.0)


def msarnn_loss(out: SequenceOutput, motor: torch.Tensor, mask: torch.Tensor | None = None,
                alpha: float = 0.1, smooth_weight: float = 0.1, keypoints: torch.Tensor | None = None,
                keypoint_weight: float = 0.0, chunk_weight: float = 0.0) -> LossTerms:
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
    total = joint + alpha * lp
    lk = None
    if keypoints is not None:
        lk = keypoint_loss(out, keypoints, mask)
        if keypoint_weight > 0:
            total = total + keypoint_weight * lk
    lc = None
    if out.pred_chunk is not None:
        lc = chunk_loss(out, motor, mask)
        if chunk_weight > 0:
            total = total + chunk_weight * lc
    return LossTerms(total=total, motor=motor_mse, smooth=smooth, points=lp, joint=joint, keypoint=lk, chunk=lc)
