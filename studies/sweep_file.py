"""Sweep files: a list of scenario files (paths or globs) × a list of policies, validated when loaded.

    sweep = load_sweep("scenarios/sweeps/table3.toml")    # -> Sweep (scenarios with any episode override)
    for scenario, policy in sweep.runs(): ...              # scenario-major, in file order
    policy.for_task("take_kettle")                         # "expert" or a checkpoint path, as written

The schema is docs/scenarios.md ("Sweep files") and `_SweepFile` below, parsed by the project's one
typed-TOML loader (dataio.typed_toml) as scenario files are; errors are `ScenarioError`s naming the
file and key.
"""
from __future__ import annotations

import glob
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

from dataio.typed_toml import NonEmpty, Origin, check_keys, coerce, fail, from_table, show, table_keys
from studies.scenario import TASKS, Scenario, ScenarioError, load_scenario
from studies.scenario_file import read_file

POLICY_KEYS = ("name", "path", *TASKS)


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


class _Policy:
    """Parser of one `policies` entry (dataio.typed_toml): "expert", a checkpoint path, or a table
    {name = ..., path = ..., <task> = path}."""

    def describe(self, typ: Any = None) -> str:
        return '"expert", a checkpoint path or a table {name = ..., <task> = path}'

    def parse(self, value: Any, typ: Any, where: Origin, error: type[Exception]) -> PolicyRef:
        if isinstance(value, str):
            if not value:
                raise fail(where, error, 'expected "expert" or a checkpoint path, got an empty string')
            return PolicyRef(name=value, path=value)
        if not isinstance(value, dict):
            raise fail(where, error, f"expected {self.describe()}, got {show(value)}")
        check_keys(value, POLICY_KEYS, where, error)
        table = coerce(value, dict[str, str], where, error)
        path = table.get("path")
        return PolicyRef(name=table.get("name", path if path is not None else "policy"), path=path,
                         per_task=tuple((t, table[t]) for t in TASKS if t in table))


@dataclass(frozen=True, kw_only=True)
class _SweepFile:
    """A sweep file as written: the schema the loader reads."""

    name: str | None = None  # default: the file's stem
    description: str = ""
    scenarios: Annotated[tuple[str, ...], NonEmpty("paths or globs")]
    policies: Annotated[tuple[Annotated[PolicyRef, _Policy()], ...], NonEmpty("policies")]
    episodes: int | None = field(default=None, metadata={"ge": 1, "le": 100_000})


SWEEP_KEYS: dict[str, tuple[str, ...]] = {"": table_keys(_SweepFile),
                                          "policies[]": POLICY_KEYS}


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; its scenario paths/globs are relative to the sweep file.
    Policy checkpoint paths are kept as written (the runner resolves them). Raises ScenarioError."""
    path = Path(path)
    top = Origin(path)
    raw = from_table(_SweepFile, read_file(path, "sweep file"), top, ScenarioError)
    files: list[Path] = []
    for j, pat in enumerate(raw.scenarios):
        hits = sorted(glob.glob(str(path.parent / pat)))
        if not hits:
            raise fail(top.at("scenarios").item(j), ScenarioError, f"{pat!r} matches no file (relative to {path.parent})")
        files.extend(Path(h) for h in hits if Path(h) not in files)
    scenarios = tuple(load_scenario(f) for f in files)
    if raw.episodes is not None:
        scenarios = tuple(s.with_episodes(raw.episodes) for s in scenarios)
    tasks = {s.task for s in scenarios}
    for j, p in enumerate(raw.policies):
        missing = sorted(t for t in tasks if p.path is None and t not in dict(p.per_task))
        if missing:
            raise fail(top.at("policies").item(j), ScenarioError, f"no checkpoint for task(s) {', '.join(missing)} "
                       "used by this sweep; give `path` or one per task")
    names = [p.name for p in raw.policies]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise fail(top.at("policies"), ScenarioError, f"policy names must be unique; repeated: {', '.join(dup)} (set `name`)")
    return Sweep(path=path, name=raw.name if raw.name is not None else path.stem, description=raw.description,
                 scenarios=scenarios, policies=raw.policies, episodes=raw.episodes)
