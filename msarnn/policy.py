"""The online MSARNN policy for `robot_hal.loop.run_episode`.

    policy = MSARNNPolicy.from_checkpoint("runs/kettle_msa", device="cpu", threads=1)
    policy.reset()                       # zero recurrent state; call at the start of every episode
    action = policy.step(obs)            # obs: robot_hal.interface.Observation
    action.target                        # (13,) float64 R̂_{t+1}, de-normalized [rad, m] — sent as the target
    action.info["points_left"]           # (N, 2) float64 P_t extracted from obs.left
    action.info["pred_points_left"]      # (N, 2) float64 P̂_{t+1} predicted for the next image
    action.info["latency_s"]             # wall time of this step [s]

Points are (row, col) normalized to [0, 1]: row = h/(H-1) from the top edge, col = w/(W-1) from the
left edge, in any image size (multiply by (H-1, W-1) of the camera image to draw them).

Per step (the shared preprocessing of msarnn.online.OnlinePolicy): both images are resized to the
model's H×W with msarnn.data.resize_images (cv2 INTER_AREA, the function training used) and scaled
to [0, 1]; obs.motor is z-scored with the checkpoint's statistics; one MSARNN.step carries the hierarchical-LSTM state to the next call;
the predicted next motor state R̂_{t+1} is de-normalized and returned as the target. For the mono
variant only obs.left is used.

Speed: the policy's model runs with msarnn.attention.FoldedSpatialAttention (BatchNorm folded into
the convolutions, 1×1 projections as NHWC matmuls; same function up to float rounding) and, by
default, with bf16 autocast for the CNN stages exactly when the checkpoint was trained with it
(`bf16=None`; the cpu recipe trains in bf16, so inference then sees the numerics it was trained
with). Measured figures: docs/model.md and benchmarks/bench_policy.py.

Threads: `from_checkpoint(threads=1)` calls torch.set_num_threads(1) once, when the policy is
created. That is process-wide: it also applies to any other torch work in the process (the
simulation side does not use torch's thread pool). Pass threads=None to leave it alone.
`from_checkpoint` also runs one warm-up step (then resets), so the first control step does not pay
for oneDNN's kernel selection.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from msarnn.checkpoint import CheckpointError, load_checkpoint
from msarnn.config import VARIANTS
from msarnn.model import MSARNN
from msarnn.online import OnlinePolicy, set_threads, train_bf16
from msarnn.data import MotorNormalizer
from robot_hal.loop import PolicyAction


class MSARNNPolicy(OnlinePolicy):
    def __init__(self, model: MSARNN, normalizer: MotorNormalizer, device: str | torch.device = "cpu",
                 bf16: bool = False, checkpoint_path: Path | None = None, fold: bool = True):
        super().__init__(model, normalizer, device=device, checkpoint_path=checkpoint_path)
        if fold:
            self.model.fold_for_inference()
        self.model.set_bf16(bf16)
        self.bf16 = bool(bf16)
        self._state = None

    @classmethod
    def from_checkpoint(cls, path: str | Path, device: str = "cpu", threads: int | None = 1, bf16: bool | None = None,
                        expect_variant: str | None = None, warmup: bool = True, fold: bool = True) -> "MSARNNPolicy":
        """Load a checkpoint folder (or a run folder's newest checkpoint) as a ready policy.

        bf16=None follows the checkpoint's training config (run.bf16); fold=False keeps the plain
        eval-mode encoder (for comparisons)."""
        set_threads(threads)
        ckpt = load_checkpoint(path, expect_variant=expect_variant)
        if ckpt.model_config.variant not in VARIANTS:
            raise CheckpointError(f"{ckpt.path}: variant {ckpt.model_config.variant!r} is a baseline, not MSARNN; "
                                  f"load it with studies.policies.load_policy (MSARNN-only tools such as "
                                  f"`msarnn look` and `msarnn export` do not apply to it)")
        policy = cls(ckpt.build_model(device), ckpt.normalizer, device=device,
                     bf16=train_bf16(ckpt.meta) if bf16 is None else bf16, checkpoint_path=ckpt.path, fold=fold)
        policy.adopt(ckpt)
        if warmup:
            policy.warmup()
        return policy

    def reset(self) -> None:
        super().reset()
        self._state = None

    @torch.inference_mode()
    def episode_points(self, left: np.ndarray, right: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        """A recorded episode's frames (T, H0, W0, 3) uint8 per eye → its attention points (T, N, 2) per eye,
        float32, as `step` computes them (the same preprocessing; Mono: the left eye's for both)."""
        lt = torch.cat([self.images(f) for f in left])
        rt = lt if self.config.variant == "mono" else torch.cat([self.images(f) for f in right])
        pl, pr = self.model.extract_points(lt, rt)
        return pl.float(), pr.float()

    @torch.inference_mode()
    def step(self, obs) -> PolicyAction:
        t0 = time.perf_counter()
        left = self.images(obs.left)
        right = left if self.config.variant == "mono" else self.images(obs.right)
        out, self._state = self.model.step(left, right, self.motor_in(obs), self._state)
        target = self.motor_out(out.pred_motor[0])
        info = {
            "points_left": out.points_left[0].cpu().numpy().astype(np.float64),
            "points_right": out.points_right[0].cpu().numpy().astype(np.float64),
            "pred_points_left": out.pred_left[0].cpu().numpy().astype(np.float64),
            "pred_points_right": out.pred_right[0].cpu().numpy().astype(np.float64),
            "h_motor": self._state.h_motor[0].float().cpu().numpy(),  # (motor_hidden,) low-level motor LSTM h
            "step": self._t,
            "latency_s": time.perf_counter() - t0,
        }
        self._t += 1
        return PolicyAction(target=target, info=info)
