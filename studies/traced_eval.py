"""An evaluation folder's traced episodes beside the scenario file they ran, for the diagnostics that rebuild
each episode's world from it (scripts/reach_gain.py, scripts/pinch_height.py):

    records, scenario = traced_episodes(Path("runs/eval/rc-fr1-validation"), Path("scenarios/retrieve_clothing/validation.toml"))
    with scenario_world(scenario.episode(records[0]["episode"]), render=False) as world: ...

Every problem is a TracedEvalError whose message names the folder or file and what to run instead.
"""
from __future__ import annotations

import dataclasses
import json
import zipfile
from pathlib import Path

import numpy as np


class TracedEvalError(ValueError):
    pass


def traced_episodes(run: Path, scenario_path: Path, task: str | None = None) -> tuple[list[dict], object]:
    """(records of `run`/episodes.jsonl, each with a trace; the Scenario of `scenario_path`, extended to cover
    every recorded episode index). `task`: the task the caller measures, when only one is meaningful."""
    from studies.scenario import ScenarioError, load_scenario

    index = Path(run) / "episodes.jsonl"
    if not index.is_file():
        raise TracedEvalError(f"{index}: no such file (an evaluation folder of `msarnn eval --traces`)")
    try:
        scenario = load_scenario(scenario_path)
    except ScenarioError as e:
        raise TracedEvalError(str(e)) from None
    if task is not None and scenario.task != task:
        raise TracedEvalError(f"{scenario_path}: a {scenario.task} scenario; this measures {task}")
    records = []
    for n, line in enumerate(index.read_text().splitlines(), start=1):
        if line.strip():
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError as e:
                raise TracedEvalError(f"{index}: line {n} is not a JSON record ({e.msg}; a run killed while writing? "
                                      "re-run `msarnn eval --resume` into it)") from None
    if not records:
        raise TracedEvalError(f"{index}: no episodes")
    if any(r.get("task") != scenario.task for r in records):
        raise TracedEvalError(f"{index}: holds episodes of another task than {scenario_path}'s {scenario.task}")
    for r in records:
        if not r.get("trace"):
            raise TracedEvalError(f"{index}: episode {r['episode']} has no trace (run `msarnn eval` with --traces)")
    episodes = max([scenario.episodes] + [r["episode"] + 1 for r in records])
    return records, dataclasses.replace(scenario, episodes=episodes)


FINGER = 7  # motor index of the left finger's opening [m] (robot_hal.interface.FINGERS)


def closing_step(motor, open_above: float, closed_below: float) -> int | None:
    """motor (T, D) observed → the first step whose finger opening is below `closed_below` after one above
    `open_above` (a gripper that closes after having been open), or None when it never does."""
    armed = False
    for t, opening in enumerate(np.asarray(motor)[:, FINGER]):
        if opening > open_above:
            armed = True
        elif armed and opening < closed_below:
            return t
    return None


def median_range(values: list[float], signed: bool = False) -> str:
    """'median (min…max)' at one decimal ('+' signs when `signed`), '–' for no values."""
    if not values:
        return "–"
    f = "+.1f" if signed else ".1f"
    return f"{np.median(values):{f}} ({min(values):{f}}…{max(values):{f}})"


def trace_motor(record: dict):
    """(T, D) the observed motor states of one traced episode's record; a TracedEvalError naming the trace
    file when it is missing or unreadable (e.g. truncated)."""
    try:
        with np.load(record["trace"]) as z:
            return np.asarray(z["motor"])
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as e:
        raise TracedEvalError(f"{record['trace']}: not a readable trace with 'motor' ({type(e).__name__}: {e})") from None
