"""MSARNN: a weight-shared attention encoder for both eyes + the hierarchical LSTM.

    model = MSARNN(ModelConfig(variant="msa", image_height=32, image_width=64))
    out, state = model(left, right, motor)          # whole sequences (training, open loop)
    #   left, right: (B, T, 3, H, W) float in [0, 1] (or uint8, divided by 255)
    #   motor:       (B, T, D) normalized R_t (msarnn.data.MotorNormalizer)
    #   out.points_left/right (B, T, N, 2): P_t extracted by the encoder from the images at t
    #   out.pred_left/right   (B, T, N, 2): P̂_{t+1} predicted at step t
    #   out.pred_motor        (B, T, D):    R̂_{t+1} predicted at step t (normalized)
    #   out.pred_chunk        (B, T, H, D): R̂_{t+1..t+H} from the chunk head (only with chunk_horizon H > 0)
    step_out, state = model.step(left_t, right_t, motor_t, state)   # one control step, (B, ...) each

Variants (ModelConfig.variant):
    msa   stereo, multistage spatial attention (the paper's model)
    sa    stereo, single-stage spatial attention from the final CNN stage (SARNN ablation)
    mono  MSA with the right image replaced by a copy of the left one; architecture, parameters and
          cost unchanged (the copy really goes through the encoder, so BatchNorm statistics and
          latency are those of a stereo pair)

One encoder module serves both eyes: each call stacks left and right frames into one batch, so the
weights (and, in training, the BatchNorm batch statistics) are shared.

Points are (row, col) in [0, 1] (see msarnn.attention).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch
from torch import nn

from msarnn.attention import FoldedSpatialAttention, MultistageSpatialAttention, SingleStageSpatialAttention
from msarnn.config import VARIANTS, ModelConfig
from msarnn.hlstm import HierarchicalLSTM, HLSTMState


@dataclass
class SequenceOutput:
    points_left: torch.Tensor   # (B, T, N, 2) P_t
    points_right: torch.Tensor  # (B, T, N, 2)
    pred_left: torch.Tensor     # (B, T, N, 2) P̂_{t+1}
    pred_right: torch.Tensor    # (B, T, N, 2)
    pred_motor: torch.Tensor    # (B, T, D)    R̂_{t+1}, normalized
    pred_chunk: torch.Tensor | None = None  # (B, T, H, D) R̂_{t+1..t+H} (chunk head, training aid), or None


@dataclass
class StepOutput:
    points_left: torch.Tensor   # (B, N, 2)
    points_right: torch.Tensor  # (B, N, 2)
    pred_left: torch.Tensor     # (B, N, 2)
    pred_right: torch.Tensor    # (B, N, 2)
    pred_motor: torch.Tensor    # (B, D)


def build_encoder(cfg: ModelConfig) -> nn.Module:
    if cfg.variant not in VARIANTS:
        raise ValueError(f"unknown variant {cfg.variant!r}; allowed: {list(VARIANTS)}")
    cls = SingleStageSpatialAttention if cfg.variant == "sa" else MultistageSpatialAttention
    return cls(num_points=cfg.num_points, channels=tuple(cfg.channels), temperature=cfg.temperature,
               image_height=cfg.image_height, image_width=cfg.image_width, gain_init=cfg.attention_gain_init,
               strides=tuple(cfg.strides), padding_mode=cfg.padding)


def _as_float_images(x: torch.Tensor) -> torch.Tensor:
    return x.float().div_(255.0) if x.dtype == torch.uint8 else x


class MSARNN(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.config = cfg
        self.encoder = build_encoder(cfg)
        self.hlstm = HierarchicalLSTM(num_points=cfg.num_points, motor_dim=cfg.motor_dim,
                                      point_hidden=cfg.point_hidden, motor_hidden=cfg.motor_hidden)
        # Auxiliary action-chunk head (training aid; only present when chunk_horizon > 0, so the
        # paper model's state_dict keys are unchanged). It reads the motor LSTM's hidden state h^j_t,
        # the same one the R̂_{t+1} head reads, so what it must know (where the motion goes over the
        # next H steps, which depends on the object) is in the state the policy acts from.
        if cfg.chunk_horizon > 0:
            self.chunk_head = nn.Linear(cfg.motor_hidden, cfg.chunk_horizon * cfg.motor_dim)
        # Optional stand-ins for self.encoder, kept off the module tree so state_dict keys never change:
        # in training mode e.g. its torch.compile'd twin (shares the parameters); in eval mode e.g. a
        # FoldedSpatialAttention copy (the online policy).
        self._train_encoder: Callable[[torch.Tensor], torch.Tensor] | None = None
        self._eval_encoder: Callable[[torch.Tensor], torch.Tensor] | None = None

    def set_encoder_fn(self, fn: Callable[[torch.Tensor], torch.Tensor] | None) -> None:
        """Use `fn` instead of self.encoder in training mode (e.g. torch.compile(model.encoder))."""
        object.__setattr__(self, "_train_encoder", fn)

    def fold_for_inference(self) -> None:
        """Eval mode from now on, with a BatchNorm-folded copy of the encoder (msarnn.attention).

        The copy is a snapshot: call again after changing the weights."""
        self.eval()
        object.__setattr__(self, "_eval_encoder", FoldedSpatialAttention(self.encoder))

    def set_bf16(self, enabled: bool) -> None:
        """bf16 autocast for the CNN stages (runtime switch; weights stay float32)."""
        self.encoder.bf16 = bool(enabled)
        if self._eval_encoder is not None:
            self._eval_encoder.bf16 = bool(enabled)

    def initial_state(self, batch_size: int, device: torch.device | str | None = None) -> HLSTMState:
        device = device if device is not None else next(self.parameters()).device
        return self.hlstm.initial_state(batch_size, device)

    def extract_points(self, left: torch.Tensor, right: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """left, right: (M, 3, H, W) → P_left, P_right (M, N, 2). Mono uses left for both eyes."""
        left = _as_float_images(left)
        fn = self._train_encoder if self.training else self._eval_encoder
        encoder = fn if fn is not None else self.encoder
        if self.config.variant == "mono":
            # the right eye sees a copy of the left: encode it once. Same function and gradients as
            # encoding [left, left] (a duplicated batch has the same BN mean and variance; only the
            # running-variance update's n/(n-1), n = frames·H·W, differs, negligibly), half the cost.
            points = encoder(left)
            return points, points
        right = _as_float_images(right)
        m = left.shape[0]
        frames = torch.cat([left, right], dim=0)  # one batch: shared weights and BN statistics
        points = encoder(frames)
        return points[:m], points[m:]

    def forward(self, left: torch.Tensor, right: torch.Tensor, motor: torch.Tensor,
                state: HLSTMState | None = None) -> tuple[SequenceOutput, HLSTMState]:
        if left.ndim != 5 or left.shape != right.shape:
            raise ValueError(f"left/right must both be (B, T, 3, H, W); got {tuple(left.shape)} and {tuple(right.shape)}")
        b, t = left.shape[:2]
        if motor.shape != (b, t, self.config.motor_dim):
            raise ValueError(f"motor must be (B={b}, T={t}, D={self.config.motor_dim}), got {tuple(motor.shape)}")
        p_left, p_right = self.extract_points(left.flatten(0, 1), right.flatten(0, 1))
        n = self.config.num_points
        p_left = p_left.reshape(b, t, n, 2)
        p_right = p_right.reshape(b, t, n, 2)
        if state is None:
            state = self.initial_state(b, motor.device)
        preds_l, preds_r, preds_j, hidden_j = [], [], [], []
        keep_hidden = self.config.chunk_horizon > 0  # the chunk head reads h^j_t at every step
        for i in range(t):  # full BPTT: the graph spans the whole sequence
            pl, pr, pj, state = self.hlstm.step(p_left[:, i], p_right[:, i], motor[:, i], state)
            preds_l.append(pl)
            preds_r.append(pr)
            preds_j.append(pj)
            if keep_hidden:
                hidden_j.append(state.h_motor)
        chunk = None
        if keep_hidden:
            chunk = self.chunk_head(torch.stack(hidden_j, 1)).reshape(b, t, self.config.chunk_horizon, self.config.motor_dim)
        out = SequenceOutput(p_left, p_right, torch.stack(preds_l, 1), torch.stack(preds_r, 1), torch.stack(preds_j, 1),
                             chunk)
        return out, state

    def step(self, left: torch.Tensor, right: torch.Tensor, motor: torch.Tensor,
             state: HLSTMState | None = None) -> tuple[StepOutput, HLSTMState]:
        """One control step: left, right (B, 3, H, W); motor (B, D) normalized."""
        if state is None:
            state = self.initial_state(motor.shape[0], motor.device)
        p_left, p_right = self.extract_points(left, right)
        pl, pr, pj, state = self.hlstm.step(p_left, p_right, motor, state)
        return StepOutput(p_left, p_right, pl, pr, pj), state
