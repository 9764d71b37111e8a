"""The online baseline policies, with MSARNNPolicy's contract (robot_hal.loop.Policy).

    policy = ACTPolicy.from_checkpoint("checkpoints/take_kettle/act", threads=1)   # act and act_ap
    policy = DiffusionPolicy.from_checkpoint("checkpoints/take_kettle/dp", threads=1, seed=0)
    policy.reset()                        # at the start of every episode
    action = policy.step(obs)             # obs: robot_hal.interface.Observation
    action.target                         # (13,) float64 target for the next step [rad, m], world frame
    action.info["latency_s"]              # wall time of this step [s]; "queried": a forward pass ran this step

Per step, as MSARNNPolicy (msarnn.online.OnlinePolicy): both camera images resized to the model's H×W (msarnn.data,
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
from msarnn.online import OnlinePolicy, set_threads, train_bf16
from robot_hal.loop import PolicyAction


class _BaselinePolicy(OnlinePolicy):
    """What every baseline policy shares beyond OnlinePolicy: loading a baseline checkpoint."""

    VARIANTS: tuple[str, ...] = ()

    @classmethod
    def from_checkpoint(cls, path: str | Path, device: str = "cpu", threads: int | None = 1, warmup: bool = True,
                        **kwargs):
        """A checkpoint folder (or a run folder's newest) → a ready policy. threads: torch.set_num_threads (process-wide)."""
        set_threads(threads)
        ckpt = load_checkpoint(path)
        if ckpt.model_config.variant not in cls.VARIANTS:
            raise ValueError(f"{ckpt.path}: variant {ckpt.model_config.variant!r} is not one of {cls.__name__}'s {cls.VARIANTS}")
        model = ckpt.build_model(device)
        model.set_bf16(train_bf16(ckpt.meta))
        policy = cls(model, ckpt.normalizer, device=device, checkpoint_path=ckpt.path, **kwargs)
        policy.adopt(ckpt)
        if warmup:
            policy.warmup()
        return policy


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
        left, right, state = self.images(obs.left), self.images(obs.right), self.motor_in(obs)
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
        target = self.motor_out((w[:, None] * preds).sum(0) / w.sum())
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
        current = (self.images(obs.left)[0], self.images(obs.right)[0], self.motor_in(obs)[0])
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
        target = self.motor_out(self._queue.popleft())
        info = {"step": self._t, "queried": queried, "sampling_steps": cfg.num_inference_steps,
                "queue": len(self._queue), "latency_s": time.perf_counter() - t0}
        self._t += 1
        return PolicyAction(target=target, info=info)
