"""Shared helpers for the msarnn tests: tiny configs and synthetic episodes on disk.

Synthetic episode: a bright square moves across a dark, lightly textured image; its position is a
smooth function of time and of the episode's phase, and so are the 13 motor values. The right image
is the left one shifted by a few columns (a constant disparity). Small images (16×32 by default)
keep every test fast.
"""
from __future__ import annotations

import numpy as np
import pytest
import torch

from msarnn.config import DataConfig, ModelConfig, OptimConfig, RunConfig, TrainConfig
from dataio.dataset import Episode, episode_path, write_episode


def synthetic_episode(seed: int, T: int = 12, H: int = 16, W: int = 32) -> Episode:
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0, 2 * np.pi)
    t = np.arange(T)
    s = np.sin(0.4 * t + phase)
    c = np.cos(0.3 * t + phase)
    motor = np.stack([np.sin(0.25 * t * (1 + k / 13) + phase + k) * (0.2 + 0.05 * k) for k in range(13)], 1)
    motor[:, 0] = 0.5 * s
    motor[:, 1] = 0.5 * c
    base = (rng.integers(0, 40, size=(H, W, 3))).astype(np.uint8)
    left = np.repeat(base[None], T, 0).copy()
    rows = np.round((0.5 + 0.35 * s) * (H - 4)).astype(int)
    cols = np.round((0.5 + 0.35 * c) * (W - 8)).astype(int) + 2
    for i in range(T):
        left[i, rows[i]:rows[i] + 4, cols[i]:cols[i] + 4] = (230, 60, 40)
    right = np.roll(left, -2, axis=2)
    meta = {"schema_version": 1, "package_version": "test", "task": "synthetic", "seed": int(seed),
            "stage_names": ["done"], "control_rate_hz": 10.0}
    return Episode(left=left, right=right, motor=motor.astype(np.float32), target=motor.astype(np.float32),
                   stages=np.zeros((T, 1), bool), meta=meta)


def write_synthetic_dataset(folder, n: int = 4, T: int = 12, H: int = 16, W: int = 32, lengths=None):
    for i in range(n):
        write_episode(episode_path(folder, i), synthetic_episode(100 + i, T if lengths is None else lengths[i], H, W))
    return folder


def offset_commands(folder, offset: float, dof: int):
    """Rewrite every episode of `folder` so that its commands differ from its states by `offset` on `dof`
    (as a press or a squeeze does: the command goes further than the state it reaches). Returns folder."""
    import dataclasses

    from dataio.dataset import list_episodes, load_episode, write_episode

    for path in list_episodes(folder):
        ep = load_episode(path)
        target = ep.motor.copy()
        target[:, dof] += offset
        write_episode(path, dataclasses.replace(ep, target=target))
    return folder


def tiny_model_config(variant: str = "msa", H: int = 16, W: int = 32) -> ModelConfig:
    return ModelConfig(variant=variant, image_height=H, image_width=W, num_points=3, channels=(4, 8, 8),
                       point_hidden=12, motor_hidden=16)


def tiny_train_config(variant: str = "msa", steps: int = 6, **optim) -> TrainConfig:
    o = dict(lr=3e-3, batch_size=2, steps=steps, grad_clip=1.0)
    o.update(optim)
    return TrainConfig(recipe="cpu", model=tiny_model_config(variant),
                       data=DataConfig(val_fraction=0.25, brightness=0.1, contrast=0.1, color=0.05, shift_px=1),
                       optim=OptimConfig(**o),
                       run=RunConfig(seed=3, device="cpu", threads=1, checkpoint_every=2, val_every=3, log_every=2))


@pytest.fixture(autouse=True, scope="session")
def _one_thread():
    """Tiny models: one thread is several times faster than two on a shared 2-core machine."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture
def dataset_dir(tmp_path):
    return write_synthetic_dataset(tmp_path / "data", n=4)
