"""The baselines as a policy kind of the study runner's registry (studies.policies): three functions,
torch imported only when a checkpoint is loaded.

    claims(path)            a checkpoint (or run folder) whose checkpoint.json names act, act_ap or dp
    load(path, threads)     ACTPolicy (act, act_ap) or DiffusionPolicy (dp), msarnn.baselines.policy
    trained_task(path)      load the description and weights, build the model (the weights fit), return its task
"""
from __future__ import annotations

import json
from pathlib import Path

from msarnn.baselines import BASELINE_VARIANTS

META_FILE = "checkpoint.json"


def checkpoint_variant(path: Path) -> str | None:
    """The `variant` of a checkpoint folder (or a run folder's newest step), read cheaply; None if unreadable."""
    path = Path(path)
    if path.is_file():
        path = path.parent
    meta = path / META_FILE
    if not meta.is_file():
        steps = sorted((path / "checkpoints").glob(f"step_*/{META_FILE}"))
        if not steps:
            return None
        meta = steps[-1]
    try:
        return json.loads(meta.read_text(encoding="utf-8")).get("variant")
    except (OSError, ValueError, AttributeError):
        return None


def claims(path: Path) -> bool:
    return checkpoint_variant(path) in BASELINE_VARIANTS


def load(path: Path, threads: int | None = 1):
    from msarnn.baselines.policy import ACTPolicy, DiffusionPolicy

    cls = DiffusionPolicy if checkpoint_variant(path) == "dp" else ACTPolicy
    return cls.from_checkpoint(path, device="cpu", threads=threads)


def trained_task(path: Path) -> str | None:
    from msarnn.checkpoint import checkpoint_task, load_checkpoint

    ckpt = load_checkpoint(path)
    ckpt.build_model()  # the weights fit the architecture the description names
    return checkpoint_task(ckpt.meta)
