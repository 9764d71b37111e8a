"""MSARNN as a policy kind of the study runner's registry (studies.policies): three functions, torch
imported only when a checkpoint is loaded.

    claims(path)            a checkpoint folder (checkpoint.json) or a run folder with checkpoints/step_*,
                            unless its variant is a baseline's
    load(path, threads)     msarnn.policy.MSARNNPolicy.from_checkpoint (CPU, `threads` torch threads)
    trained_task(path)      load the description and weights, build the model (the weights fit), return its task
"""
from __future__ import annotations

from pathlib import Path

META_FILE = "checkpoint.json"  # msarnn.checkpoint.META_FILE, named here so claiming imports no torch


def claims(path: Path) -> bool:
    """MSARNN's checkpoints: every checkpoint whose variant is not a baseline's (msarnn.baselines.policy_kind)."""
    from msarnn.baselines.policy_kind import claims as is_baseline

    path = Path(path)
    if path.is_file():
        path = path.parent
    mine = (path / META_FILE).is_file() or any((path / "checkpoints").glob(f"step_*/{META_FILE}"))
    return mine and not is_baseline(path)


def load(path: Path, threads: int | None = 1):
    from msarnn.policy import MSARNNPolicy

    return MSARNNPolicy.from_checkpoint(path, device="cpu", threads=threads)


def trained_task(path: Path) -> str | None:
    from msarnn.checkpoint import checkpoint_task, load_checkpoint

    ckpt = load_checkpoint(path)
    ckpt.build_model()  # the weights fit the architecture the description names
    return checkpoint_task(ckpt.meta)
