"""What every online policy of this package shares (MSARNN, its ablations and the baselines).

    class MyPolicy(OnlinePolicy):
        def step(self, obs):
            left = self.images(obs.left)                 # (1, 3, H, W) float in [0, 1], the model's H×W
            state = self.motor_in(obs)                   # (1, D) z-scored, odometry frame when trained so
            ...
            return PolicyAction(target=self.motor_out(pred), info=...)   # (D,) float64, world frame

The facts a checkpoint carries are read here once, for every policy: the task of its training data,
the control rate of that data (`control_rate_hz`; robot_hal.loop.run_episode refuses a robot at
another rate), the base-pose frame and representation of its normalization (`base_frame "start"`: odometry
from the episode's first observation; `base_repr "velocity"`: the per-step displacement) and the camera size a warm-up step uses (the URDF's, via RobotSpec).
Per step, images are resized with msarnn.data.resize_images (cv2 INTER_AREA, the function training
used) and scaled to [0, 1]; obs.motor (D,) is z-scored with the checkpoint's statistics.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from msarnn.checkpoint import Checkpoint, checkpoint_control_rate, checkpoint_task
from msarnn.data import MotorNormalizer, resize_images, to_model_images
from robot_hal.interface import MOTOR_DOF, Observation


def set_threads(threads: int | None) -> None:
    """torch.set_num_threads(threads) (process-wide), or nothing for None."""
    if threads is not None:
        torch.set_num_threads(int(threads))


def train_bf16(meta: dict) -> bool:
    """Whether the encoder should run under bf16 autocast to see what training saw: for a stage-2
    checkpoint (msarnn.stage2) the precision its points were cached in (stage2.points_bf16), else
    (stage 1, and stage 3, which trains the encoder again) whether the CNN stages trained under bf16
    autocast (run.bf16)."""
    cfg = meta.get("train_config") or {}
    stage2 = cfg.get("stage2") or {}
    s1, step = int((cfg.get("optim") or {}).get("steps", 0)), int(meta.get("step", 0))
    if stage2.get("steps", 0) > 0 and s1 < step <= s1 + int(stage2.get("steps", 0)):
        return bool(stage2.get("points_bf16", False))
    return bool((cfg.get("run") or {}).get("bf16", False))


class OnlinePolicy:
    """Base of the online policies: checkpoint facts, preprocessing, the odometry frame, warm-up.

    Subclasses set `self.model` (with `.config`: image_height, image_width, motor_dim, variant) and
    implement `step(obs) -> PolicyAction` and, when they keep more state, `reset()` (calling super)."""

    def __init__(self, model: torch.nn.Module, normalizer: MotorNormalizer, device: str | torch.device = "cpu",
                 checkpoint_path: Path | None = None):
        self.model = model.to(device).eval()
        self.normalizer = normalizer
        self.device = torch.device(device)
        self.config = model.config
        self.checkpoint_path = checkpoint_path
        self.task: str | None = None   # the task of the training data, from the checkpoint (None: unknown)
        # the control rate of the training data [Hz]; robot_hal.loop.run_episode refuses a robot at another rate
        self.control_rate_hz: float | None = None
        self.control_rate_note: str | None = None  # set when the rate is assumed (a checkpoint from before it was recorded)
        self._codec = normalizer.codec()   # the base as the model sees it (odometry frame, pose or velocity)
        self._t = 0

    def adopt(self, ckpt: Checkpoint) -> None:
        """Take the checkpoint's task and control rate."""
        self.task = checkpoint_task(ckpt.meta)
        self.control_rate_hz, self.control_rate_note = checkpoint_control_rate(ckpt.meta, ckpt.path)

    @property
    def variant(self) -> str:
        return self.config.variant

    def reset(self) -> None:
        self._codec.reset()
        self._t = 0

    def warmup(self, height: int | None = None, width: int | None = None) -> None:
        """One step on a blank camera-size image pair (the URDF's camera size unless given), then reset
        (absorbs first-call overheads such as oneDNN's kernel selection)."""
        if height is None or width is None:
            from robot_hal.urdf_spec import load_robot_spec

            spec = load_robot_spec()
            height, width = spec.camera_height, spec.camera_width
        img = np.zeros((height, width, 3), np.uint8)
        motor = self.normalizer.mean.astype(np.float64) if self.config.motor_dim == MOTOR_DOF else np.zeros(MOTOR_DOF)
        self.step(Observation.from_motor(img, img, motor))
        self.reset()

    def images(self, img: np.ndarray) -> torch.Tensor:
        """(H0, W0, 3) uint8 camera image → (1, 3, H, W) float in [0, 1] at the model's H×W."""
        h, w = self.config.image_height, self.config.image_width
        return to_model_images(resize_images(img, h, w))[None].to(self.device)

    def motor_in(self, obs) -> torch.Tensor:
        """obs.motor (D,) → (1, D) z-scored, the base as the checkpoint's normalization says (odometry frame
        of the episode's first observation for base_frame "start"; the displacement since the last
        observation for base_repr "velocity": robot_hal.odometry.BaseCodec)."""
        motor = np.asarray(obs.motor, dtype=np.float64)
        if motor.shape != (self.config.motor_dim,):
            raise ValueError(f"obs.motor has shape {motor.shape}; the model expects ({self.config.motor_dim},)")
        return torch.from_numpy(self.normalizer.normalize(self._codec.encode(motor)))[None].to(self.device)

    def motor_out(self, normalized: torch.Tensor) -> np.ndarray:
        """(D,) normalized prediction → (D,) float64 target [rad, m] in the world frame."""
        target = np.asarray(self.normalizer.denormalize(normalized.float().cpu().numpy()), dtype=np.float64)
        return self._codec.decode(target)
