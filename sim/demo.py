"""The main job's defaults: the demo sweep with the shipped checkpoints where they exist.

`msarnn demo` runs `scenarios/sweeps/demo.toml` (a few episodes of each disturbance condition). Its
policies are replaced by the shipped MSARNN checkpoints (`checkpoints/<task>/msa/`) when every task of
the sweep has one; otherwise the scripted expert runs, and the demo says so.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from sim.scenario import PolicyRef, load_sweep

PROJECT_ROOT = Path(__file__).resolve().parents[1]
DEMO_SWEEP = PROJECT_ROOT / "scenarios" / "sweeps" / "demo.toml"
CHECKPOINTS = PROJECT_ROOT / "checkpoints"


def shipped_checkpoint(task: str, variant: str = "msa") -> Path | None:
    """The committed checkpoint folder of `task` (with its model card), or None."""
    d = CHECKPOINTS / task / variant
    return d if (d / "config.json").exists() else None


def demo_sweep(path: str | Path | None = None):
    """(Sweep, description of the policy used)."""
    sweep = load_sweep(path or DEMO_SWEEP)
    tasks = sorted({s.task for s in sweep.scenarios})
    found = {t: shipped_checkpoint(t) for t in tasks}
    if all(found.values()):
        policy = PolicyRef(name="MSARNN", path=None, per_task=tuple((t, str(p)) for t, p in found.items()))
        return replace(sweep, policies=(policy,)), "shipped MSARNN checkpoints: " + ", ".join(str(p) for p in found.values())
    missing = [t for t, p in found.items() if p is None]
    return replace(sweep, policies=(PolicyRef(name="expert", path="expert"),)), \
        f"scripted expert (no shipped checkpoint for {', '.join(missing)})"
