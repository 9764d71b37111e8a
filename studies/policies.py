"""The policy registry: how a policy reference in a sweep, a scenario run or on the command line becomes
a policy, without the runner naming any model package.

    policy = make_policy("expert", world)                          # the task's scripted expert
    policy = make_policy("checkpoints/take_kettle/msa", world)     # whichever kind claims the checkpoint
    check_policy("runs/act-kettle", "take_kettle")                 # before any episode: loads, fits, same task
    register_kind("act", "baselines.act.kind")                     # a new policy kind is one registration

A reference is "expert" (the task's scripted expert; it reads privileged twin state, so it needs the
world and no images) or a checkpoint path. A checkpoint's kind is found by asking each registered
kind, in registration order, whether it `claims` the path; when none does, the first kind (MSARNN, the
format of every checkpoint written before kinds existed) loads it and its error says what is missing.
A kind is a module with three functions:

    claims(path: Path) -> bool              cheap (no weights read): is this checkpoint mine?
    load(path: Path, threads: int | None) -> policy
                                            a ready policy: reset(), step(obs) -> robot_hal.loop.PolicyAction,
                                            attribute `task` (the training data's task, or None)
    trained_task(path: Path) -> str | None  load the description and weights, check they fit the
                                            architecture (raise a ValueError subclass naming the file and
                                            field), return the task it was trained on

Kinds are imported only when a reference needs them, so `import studies.policies` loads no model.
Loaded policies are cached per process (a sweep worker loads each checkpoint once).
"""
from __future__ import annotations

import functools
import importlib
from pathlib import Path
from types import ModuleType

from dataio.errors import InputError

EXPERT = "expert"
PROJECT_ROOT = Path(__file__).resolve().parents[1]

#: kind name → module implementing claims / load / trained_task (module docstring), in claim order
KINDS: dict[str, str] = {
    "msarnn": "msarnn.policy_kind",
    "baselines": "msarnn.baselines.policy_kind",   # ACT, ACT+AP, Diffusion Policy (issue 12)
    "adapter": "msarnn.adapters",                  # adapter.json folders: the π0 / SmolVLA plug-in point
}


def register_kind(name: str, module: str, first: bool = False) -> None:
    """Add a policy kind (`module` implements claims / load / trained_task). `first`: asked before the others."""
    others = {k: v for k, v in KINDS.items() if k != name}
    KINDS.clear()
    KINDS.update({name: module, **others} if first else {**others, name: module})


def _kind_module(name: str) -> ModuleType:
    return importlib.import_module(KINDS[name])


def resolve_checkpoint(ref: str, base: Path | None = None) -> Path:
    """A checkpoint path as written in a sweep or on the command line → an existing path.
    Relative paths are tried against the working directory, `base` (the sweep file's folder) and the
    project root, in that order."""
    p = Path(ref)
    candidates = [p] if p.is_absolute() else [Path.cwd() / p, *([base / p] if base else []), PROJECT_ROOT / p]
    candidates = list(dict.fromkeys(c.resolve() for c in candidates))  # each folder once (cwd may be the root)
    for c in candidates:
        if c.exists():
            return c
    raise FileNotFoundError(f"checkpoint {ref!r} not found (tried {', '.join(str(c) for c in candidates)})")


def kind_of(path: Path) -> str:
    """The registered kind that claims checkpoint `path`; the first kind when none does (module docstring)."""
    for name in KINDS:
        if _kind_module(name).claims(Path(path)):
            return name
    return next(iter(KINDS))


def policy_name(ref: str) -> str:
    """The name a policy is reported under when none is given: "expert" or the checkpoint's folder name."""
    return EXPERT if ref == EXPERT else Path(ref).stem


def needs_images(ref: str) -> bool:
    """False for the scripted expert (privileged state), so the runner may skip rendering."""
    return ref != EXPERT


@functools.lru_cache(maxsize=8)
def _load(path: str):
    return _kind_module(kind_of(Path(path))).load(Path(path), threads=1)


def load_policy(ref: str, base: Path | None = None):
    """A checkpoint reference → its policy (cached per process; one CPU thread). Not for "expert"."""
    return _load(str(resolve_checkpoint(ref, base)))


def make_policy(ref: str, world, base: Path | None = None):
    """"expert" → the task's scripted expert for this world; otherwise the checkpoint's policy, refused
    when it was trained on another task (studies.sweep checks this before any episode: check_policy)."""
    if ref == EXPERT:
        return world.task.make_expert()
    policy = load_policy(ref, base)
    task = getattr(policy, "task", None)
    if task not in (None, world.task.name):
        raise ValueError(f"checkpoint {ref} was trained on task {task!r}; this scenario's task is {world.task.name!r}")
    return policy


def check_policy(ref: str, task: str, base: Path | None = None, where: str = "", _cache: dict | None = None) -> None:
    """Everything an episode of `task` needs from policy `ref`, checked before any episode runs:
    the checkpoint exists, a kind claims it, its description and weights load and fit, and it was
    trained on `task`. Raises FileNotFoundError or the kind's error (a ValueError) naming the checkpoint."""
    if ref == EXPERT:
        return
    path = resolve_checkpoint(ref, base)
    cache = {} if _cache is None else _cache
    if path not in cache:
        cache[path] = _kind_module(kind_of(path)).trained_task(path)
    trained = cache[path]
    if trained is not None and trained != task:
        raise InputError(f"{path}: checkpoint was trained on task {trained!r}, but {where or 'the scenario'} "
                         f"is task {task!r}; give this policy a {task} checkpoint")
