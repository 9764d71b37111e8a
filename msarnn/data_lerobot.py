"""Training data from a LeRobot v3.0 dataset folder (`msarnn export-dataset --format lerobot`).

    data = load_lerobot_episodes("exports/take_kettle", height=32, width=64)   # -> msarnn.data.EpisodeData

`msarnn.data.load_episodes` dispatches here when `--data` holds meta/info.json, so `msarnn train
--data FOLDER` takes either layout. Episodes are read with `dataio.lerobot_format.read_lerobot`
(state and action exact, images decoded from the mp4s) and resized once like .npz episodes; their
names are the source .npz names, so checkpoints record the same train/validation episode names.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from msarnn.data import EpisodeData, episode_to_tensors
from dataio.dataset import DatasetError
from dataio.lerobot_format import read_lerobot


def load_lerobot_episodes(root: str | Path, height: int, width: int, log: Callable[[str], None] | None = None,
                          min_length: int = 3) -> EpisodeData:
    images, motor, names, commands = [], [], [], []
    for k, (name, ep) in enumerate(read_lerobot(root)):
        if ep.length < min_length:
            raise DatasetError(f"{root}: episode {name}: {ep.length} steps; training needs at least {min_length}")
        images.append(episode_to_tensors(ep.left, ep.right, height, width))
        motor.append(ep.motor.astype(np.float32))
        commands.append(ep.target.astype(np.float32))  # the dataset's `action`
        names.append(name)
        if log is not None and (k + 1) % 10 == 0:
            log(f"loaded {k + 1} episodes from {root} (LeRobot v3.0; resized to {height}×{width})")
    if not names:
        raise DatasetError(f"{root}: a LeRobot dataset with no episodes")
    if log is not None:
        log(f"loaded {len(names)} episodes from {root} (LeRobot v3.0; resized to {height}×{width})")
    return EpisodeData(images=images, motor=motor, names=names, height=height, width=width, commands=commands)
