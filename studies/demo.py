"""The main job's defaults: the demo sweep, with the shipped checkpoints where they exist.

`msarnn demo` runs `scenarios/sweeps/demo.toml` (two episodes of each disturbance condition of each
task) with the scripted expert, and — on the tasks that have a shipped MSARNN checkpoint
(`checkpoints/<task>/msa/checkpoint.json`) — with MSARNN too, into one run folder and one report.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from studies.scenario import PolicyRef, load_sweep

PROJECT_ROOT = Path(__file__).resolve().parents[1]
DEMO_SWEEP = PROJECT_ROOT / "scenarios" / "sweeps" / "demo.toml"
CHECKPOINTS = PROJECT_ROOT / "checkpoints"


def shipped_checkpoint(task: str, variant: str = "msa") -> Path | None:
    """The committed checkpoint folder of `task` (beside its MODEL_CARD.md), or None."""
    d = CHECKPOINTS / task / variant
    return d if (d / "checkpoint.json").exists() else None


def demo_sweeps(path: str | Path | None = None) -> list:
    """The sweeps the demo runs into one folder: the expert on every scenario, then MSARNN on the
    scenarios whose task has a shipped checkpoint (none when no checkpoint is shipped)."""
    sweep = load_sweep(path or DEMO_SWEEP)
    sweeps = [replace(sweep, policies=(PolicyRef(name="expert", path="expert"),))]
    found = {s.task: shipped_checkpoint(s.task) for s in sweep.scenarios}
    found = {t: p for t, p in found.items() if p is not None}
    if found:
        policy = PolicyRef(name="MSARNN", path=None, per_task=tuple((t, str(p)) for t, p in sorted(found.items())))
        sweeps.append(replace(sweep, scenarios=tuple(s for s in sweep.scenarios if s.task in found), policies=(policy,)))
    return sweeps
