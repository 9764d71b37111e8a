"""The online baseline policies, with MSARNNPolicy's contract (robot_hal.loop.Policy).

    policy = ACTPolicy.from_checkpoint("checkpoints/take_kettle/act", threads=1)   # act and act_ap
    policy = DiffusionPolicy.from_checkpoint("checkpoints/take_kettle/dp", threads=1, seed=0)
    policy.reset()                        # at the start of every episode
    action = policy.step(obs)             # obs: robot_hal.interface.Observation
    action.target                         # (13,) float64 target for the next step [rad, m], world frame
    action.info["latency_s"]              # wall time of this step [s]; "queried": a forward pass ran this step

Per step, as MSARNNPolicy: both camera images resized to the model's H×W (msarnn.preprocess,
cv2 INTER_AREA), scaled to [0, 1]; obs.motor in the odometry frame of the episode's first
observation when the checkpoint's normalization says base_frame "start", z-scored; the predicted
target de-normalized and returned in the world frame.

ACT (and ACT+AP): one forward pass every control step predicts a chunk of K targets for steps
t+1 … t+K; the target sent at t is the temporal ensemble (Zhao et al. 2023) of every chunk that
covers t: Σ_i w_i â_i / Σ_i w_i with w_i = exp(−k·i), i = 0 for the oldest prediction (k =
temporal_ensemble_k, 0.01). info: "chunk_size", "ensembled" (how many chunks were averaged),
and for act_ap "points_left" / "points_right" (N, 2), the MSA points (row, col) in [0, 1].

Diffusion Policy: keeps the last T_o = n_obs_steps observations (the first one repeated at the
start); when its action queue is empty it samples T_p actions with DDIM (num_inference_steps) and
queues the T_a = n_action_steps that start at the newest observation; each step sends the next
queued one. Sampling noise comes from a generator seeded at reset() (`seed`), so an episode is
reproducible. info: "queried", "sampling_steps", "queue" (targets left).
"""
from __future__ import annotations

import collections
import time
from pathlib import Path

import numpy as np
import torch

from msarnn.checkpoint import load_checkpoint
from msarnn.data import BASE, MotorNormalizer, from_start_frame, resize_images, to_model_images, to_start_frame
from robot_hal.loop import PolicyAction


class _BaselinePolicy:
    """What every baseline policy shares: loading, preprocessing, the odometry frame, timing."""

    def __init__(self, model: torch.nn.Module, normalizer: MotorNormalizer, device: str | torch.device = "cpu",
                 checkpoint_path: Path | None = None):
        self.model = model.to(device).eval()
        self.normalizer = normalizer
        self.device = torch.device(device)
        self.config = model.config
        self.checkpoint_path = checkpoint_path
        self.task: str | None = None
        self._origin = None
        self._t = 0

    @classmethod
    def from_checkpoint(cls, path: str | Path, device: str = "cpu", threads: int | None = 1, warmup: bool = True,
                        **kwargs):
        """A checkpoint folder (or a run folder's newest) → a ready policy. threads: torch.set_num_threads (process-wide)."""
        if threads is not None:
            torch.set_num_threads(int(threads))
        ckpt = load_checkpoint(path)
        if ckpt.model_config.variant not in cls.VARIANTS:
            raise ValueError(f"{ckpt.path}: variant {ckpt.model_config.variant!r} is not one of {cls.__name__}'s {cls.VARIANTS}")
        model = ckpt.build_model(device)
        bf16 = bool(((ckpt.meta.get("train_config") or {}).get("run") or {}).get("bf16", False))
        if hasattr(model, "set_bf16"):
            model.set_bf16(bf16)
        else:
            model.bf16 = bf16
        policy = cls(model, ckpt.normalizer, device=device, checkpoint_path=ckpt.path, **kwargs)
        policy.task = ckpt.meta.get("task") or (ckpt.meta.get("data") or {}).get("task")
        if warmup:
            policy.warmup()
        return policy

    @property
    def variant(self) -> str:
        return self.config.variant

    def reset(self) -> None:
        self._origin = None
        self._t = 0

    def warmup(self, height: int = 128, width: int = 256) -> None:
        """One step on a blank camera-size image pair, then reset."""
        from robot_hal.interface import Observation

        img = np.zeros((height, width, 3), np.uint8)
        m = self.normalizer.mean.astype(np.float64)
        self.step(Observation(left=img, right=img, arm_position=m[:9], arm_velocity=np.zeros(9), base=m[9:],
                              base_velocity=np.zeros(4), timestamp=0.0))
        self.reset()

    def _images(self, img: np.ndarray) -> torch.Tensor:
        """(H0, W0, 3) uint8 → (3, H, W) float in [0, 1]."""
        return to_model_images(resize_images(img, self.config.image_height, self.config.image_width)).to(self.device)

    def _state(self, obs) -> torch.Tensor:
        """obs.motor → (D,) normalized, in the odometry frame when the checkpoint says so."""
        motor = np.asarray(obs.motor, dtype=np.float64)
        if motor.shape != (self.config.motor_dim,):
            raise ValueError(f"obs.motor has shape {motor.shape}; the model expects ({self.config.motor_dim},)")
        if self.normalizer.base_frame == "start":
            if self._origin is None:
                self._origin = motor[BASE].copy()
            motor = to_start_frame(motor, self._origin)
        return torch.from_numpy(self.normalizer.normalize(motor)).to(self.device)

    def _target(self, normalized: torch.Tensor) -> np.ndarray:
        """(D,) normalized → (D,) float64 world-frame target."""
        target = np.asarray(self.normalizer.denormalize(normalized.float().cpu().numpy()), dtype=np.float64)
        return from_start_frame(target, self._origin) if self.normalizer.base_frame == "start" else target


class ACTPolicy(_BaselinePolicy):
    VARIANTS = ("act", "act_ap")

    def reset(self) -> None:
        super().reset()
        self._chunks: collections.deque = collections.deque()  # (t_query, (K, D) normalized chunk)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.reset()

    @torch.inference_mode()
    def step(self, obs) -> PolicyAction:
        t0 = time.perf_counter()
        left, right = self._images(obs.left)[None], self._images(obs.right)[None]
        state = self._state(obs)[None]
        info: dict = {}
        points = None
        if self.config.variant == "act_ap":
            points = self.model.attention_points(left, right)
            n = self.config.num_points
            info["points_left"] = points[0, :n].cpu().numpy().astype(np.float64)
            info["points_right"] = points[0, n:].cpu().numpy().astype(np.float64)
        chunk = self.model.predict(left, right, state, points=points)[0]           # (K, D): targets t+1 … t+K
        k = self.config.chunk_size
        self._chunks.append((self._t, chunk))
        while self._chunks and self._t - self._chunks[0][0] >= k:
            self._chunks.popleft()
        preds = torch.stack([c[self._t - tq] for tq, c in self._chunks])          # oldest first
        w = torch.exp(-self.config.temporal_ensemble_k * torch.arange(len(preds), dtype=preds.dtype))
        target = self._target((w[:, None] * preds).sum(0) / w.sum())
        info.update({"step": self._t, "queried": True, "chunk_size": k, "ensembled": len(preds),
                     "latency_s": time.perf_counter() - t0})
        self._t += 1
        return PolicyAction(target=target, info=info)


class DiffusionPolicy(_BaselinePolicy):
    VARIANTS = ("dp",)

    def __init__(self, *args, seed: int = 0, **kwargs):
        self.seed = int(seed)
        super().__init__(*args, **kwargs)
        self.reset()

    def reset(self) -> None:
        super().reset()
        self._obs: collections.deque = collections.deque(maxlen=self.config.n_obs_steps)
        self._queue: collections.deque = collections.deque()
        self._generator = torch.Generator().manual_seed(self.seed)

    @torch.inference_mode()
    def step(self, obs) -> PolicyAction:
        t0 = time.perf_counter()
        cfg = self.config
        current = (self._images(obs.left), self._images(obs.right), self._state(obs))
        if not self._obs:
            self._obs.extend([current] * cfg.n_obs_steps)
        else:
            self._obs.append(current)
        queried = not self._queue
        if queried:
            left = torch.stack([o[0] for o in self._obs])[None]
            right = torch.stack([o[1] for o in self._obs])[None]
            state = torch.stack([o[2] for o in self._obs])[None]
            actions = self.model.sample(left, right, state, generator=self._generator)[0]   # (T_p, D)
            lo = cfg.n_obs_steps - 1
            self._queue.extend(actions[lo:lo + cfg.n_action_steps])
        target = self._target(self._queue.popleft())
        info = {"step": self._t, "queried": queried, "sampling_steps": cfg.num_inference_steps,
                "queue": len(self._queue), "latency_s": time.perf_counter() - t0}
        self._t += 1
        return PolicyAction(target=target, info=info)
