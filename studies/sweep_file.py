"""Sweep files: a list of scenario files (paths or globs) × a list of policies, validated when loaded.

    sweep = load_sweep("scenarios/sweeps/table3.toml")    # -> Sweep (scenarios with any episode override)
    for scenario, policy in sweep.runs(): ...              # scenario-major, in file order
    policy.for_task("take_kettle")                         # "expert" or a checkpoint path, as written

The schema is docs/scenarios.md ("Sweep files"); errors are `ScenarioError`s naming the file and key,
from the same typed validation as scenario files (studies.scenario).
"""
from __future__ import annotations

import glob
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from studies.scenario import SWEEP_KEYS, TASKS, Scenario, ScenarioError, load_scenario
from studies.scenario_file import _check_keys, _integer, _read_toml, _show, _Src, _string


@dataclass(frozen=True)
class PolicyRef:
    """A policy of a sweep: "expert", one checkpoint for every task, or one per task."""

    name: str
    path: str | None = None                          # "expert" or a checkpoint path; None: per task only
    per_task: tuple[tuple[str, str], ...] = ()       # (task, checkpoint path) pairs

    def for_task(self, task: str) -> str:
        """"expert" or the checkpoint path (as written; resolved by the runner) for `task`."""
        found = dict(self.per_task).get(task, self.path)
        if found is None:
            raise KeyError(f"policy {self.name!r} has no checkpoint for task {task!r}")
        return found


@dataclass(frozen=True)
class Sweep:
    path: Path
    name: str
    description: str
    scenarios: tuple[Scenario, ...]   # episode override applied
    policies: tuple[PolicyRef, ...]
    episodes: int | None = None

    def runs(self) -> list[tuple[Scenario, PolicyRef]]:
        """Every (scenario, policy) pair, scenario-major, in file order."""
        return [(s, p) for s in self.scenarios for p in self.policies]


def _parse_policy(src: _Src, key: str, v: Any, tasks: set[str]) -> PolicyRef:
    if isinstance(v, str):
        if not v:
            raise src.error(key, 'expected "expert" or a checkpoint path, got an empty string')
        return PolicyRef(name=v, path=v)
    if not isinstance(v, dict):
        raise src.error(key, f'expected "expert", a checkpoint path or a table {{name = ..., <task> = path}}, got {_show(v)}')
    per_task = tuple((t, _string(src, f"{key}.{t}", v[t])) for t in TASKS if t in v)
    path = _string(src, f"{key}.path", v["path"]) if "path" in v else None
    missing = sorted(t for t in tasks if path is None and t not in dict(per_task))
    if missing:
        raise src.error(key, f"no checkpoint for task(s) {', '.join(missing)} used by this sweep; give `path` or one per task")
    default_name = path if path is not None else "policy"
    return PolicyRef(name=_string(src, f"{key}.name", v.get("name", default_name)), path=path, per_task=per_task)


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; its scenario paths/globs are relative to the sweep file.
    Policy checkpoint paths are kept as written (the runner resolves them). Raises ScenarioError."""
    path = Path(path)
    raw = _read_toml(path)
    _check_keys(path, raw, SWEEP_KEYS)
    src = _Src(path, {})
    for req in ("scenarios", "policies"):
        if req not in raw:
            raise ScenarioError(path, req, "required key is missing")
    pats = raw["scenarios"]
    if not isinstance(pats, list) or not pats:
        raise src.error("scenarios", f"expected a non-empty list of paths or globs, got {_show(pats)}")
    files: list[Path] = []
    for j, pat in enumerate(pats):
        pat = _string(src, f"scenarios[{j}]", pat)
        hits = sorted(glob.glob(str(path.parent / pat)))
        if not hits:
            raise src.error(f"scenarios[{j}]", f"{pat!r} matches no file (relative to {path.parent})")
        files.extend(Path(h) for h in hits if Path(h) not in files)
    episodes = raw.get("episodes")
    if episodes is not None:
        episodes = _integer(src, "episodes", episodes, 1, 100_000)
    scenarios = tuple(load_scenario(f) for f in files)
    if episodes is not None:
        scenarios = tuple(s.with_episodes(episodes) for s in scenarios)
    pols = raw["policies"]
    if not isinstance(pols, list) or not pols:
        raise src.error("policies", f"expected a non-empty list, got {_show(pols)}")
    tasks = {s.task for s in scenarios}
    policies = tuple(_parse_policy(src, f"policies[{j}]", p, tasks) for j, p in enumerate(pols))
    names = [p.name for p in policies]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise src.error("policies", f"policy names must be unique; repeated: {', '.join(dup)} (set `name`)")
    return Sweep(path=path, name=_string(src, "name", raw.get("name", path.stem)),
                 description=_string(src, "description", raw.get("description", "")),
                 scenarios=scenarios, policies=policies, episodes=episodes)
