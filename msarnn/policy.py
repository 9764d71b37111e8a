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

Per step: both images are resized to the model's H×W with msarnn.data.resize_images (cv2
INTER_AREA, the function training used) and scaled to [0, 1]; obs.motor is z-scored with the
checkpoint's statistics; one MSARNN.step carries the hierarchical-LSTM state to the next call;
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

from msarnn.checkpoint import CheckpointError, checkpoint_control_rate, checkpoint_task, load_checkpoint
from msarnn.config import VARIANTS
from msarnn.data import BASE, MotorNormalizer, from_start_frame, resize_images, to_model_images, to_start_frame
from msarnn.model import MSARNN
from robot_hal.interface import MOTOR_DOF, Observation
from robot_hal.loop import PolicyAction


class MSARNNPolicy:
    def __init__(self, model: MSARNN, normalizer: MotorNormalizer, device: str | torch.device = "cpu",
                 bf16: bool = False, checkpoint_path: Path | None = None, fold: bool = True):
        self.model = model.to(device).eval()
        if fold:
            self.model.fold_for_inference()
        self.model.set_bf16(bf16)
        self.bf16 = bool(bf16)
        self.normalizer = normalizer
        self.device = torch.device(device)
        self.checkpoint_path = checkpoint_path
        self.config = model.config
        self.task: str | None = None   # the task of the training data, from the checkpoint (None: unknown)
        # the control rate of the training data [Hz]; robot_hal.loop.run_episode refuses a robot at another rate
        self.control_rate_hz: float | None = None
        self.control_rate_note: str | None = None  # set when the rate is assumed (a checkpoint from before it was recorded)
        self._state = None
        self._origin = None
        self._t = 0

    @classmethod
    def from_checkpoint(cls, path: str | Path, device: str = "cpu", threads: int | None = 1, bf16: bool | None = None,
                        expect_variant: str | None = None, warmup: bool = True, fold: bool = True) -> "MSARNNPolicy":
        """Load a checkpoint folder (or a run folder's newest checkpoint) as a ready policy.

        bf16=None follows the checkpoint's training config (run.bf16); fold=False keeps the plain
        eval-mode encoder (for comparisons)."""
        if threads is not None:
            torch.set_num_threads(int(threads))
        ckpt = load_checkpoint(path, expect_variant=expect_variant)
        if ckpt.model_config.variant not in VARIANTS:
            raise CheckpointError(f"{ckpt.path}: variant {ckpt.model_config.variant!r} is a baseline, not MSARNN; "
                                  f"load it with studies.policies.load_policy (MSARNN-only tools such as "
                                  f"`msarnn look` and `msarnn export` do not apply to it)")
        if bf16 is None:
            bf16 = bool(((ckpt.meta.get("train_config") or {}).get("run") or {}).get("bf16", False))
        policy = cls(ckpt.build_model(device), ckpt.normalizer, device=device, bf16=bf16, checkpoint_path=ckpt.path,
                     fold=fold)
        policy.task = checkpoint_task(ckpt.meta)
        policy.control_rate_hz, policy.control_rate_note = checkpoint_control_rate(ckpt.meta, ckpt.path)
        if warmup:
            policy.warmup()
        return policy

    @property
    def variant(self) -> str:
        return self.config.variant

    def reset(self) -> None:
        self._state = None
        self._origin = None   # (3,) world base pose at the episode's first step (base_frame "start")
        self._t = 0

    def warmup(self, height: int | None = None, width: int | None = None) -> None:
        """One step on a blank camera-size image pair (the URDF's camera size unless given), then reset
        (absorbs first-call overheads)."""
        if height is None or width is None:
            from robot_hal.urdf_spec import load_robot_spec

            spec = load_robot_spec()
            height, width = spec.camera_height, spec.camera_width
        img = np.zeros((height, width, 3), np.uint8)
        d = self.config.motor_dim
        motor = self.normalizer.mean.astype(np.float64) if d == MOTOR_DOF else np.zeros(MOTOR_DOF)
        obs = Observation.from_motor(img, img, motor)
        self.step(obs)
        self.reset()

    def _images(self, img: np.ndarray) -> torch.Tensor:
        h, w = self.config.image_height, self.config.image_width
        return to_model_images(resize_images(img, h, w))[None].to(self.device)

    @torch.inference_mode()
    def step(self, obs) -> PolicyAction:
        t0 = time.perf_counter()
        left = self._images(obs.left)
        right = left if self.config.variant == "mono" else self._images(obs.right)
        motor = np.asarray(obs.motor, dtype=np.float64)
        if motor.shape != (self.config.motor_dim,):
            raise ValueError(f"obs.motor has shape {motor.shape}; the model expects ({self.config.motor_dim},)")
        start_frame = self.normalizer.base_frame == "start"
        if start_frame:  # odometry from the episode's first observation, as in training
            if self._origin is None:
                self._origin = motor[BASE].copy()
            motor = to_start_frame(motor, self._origin)
        m = torch.from_numpy(self.normalizer.normalize(motor))[None].to(self.device)
        out, self._state = self.model.step(left, right, m, self._state)
        target = np.asarray(self.normalizer.denormalize(out.pred_motor[0].float().cpu().numpy()), dtype=np.float64)
        if start_frame:
            target = from_start_frame(target, self._origin)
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
