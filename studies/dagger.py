"""`msarnn dagger`: relabel the learner's own states by the expert (DAgger in the twin, one round).

    msarnn dagger --policy runs/take_kettle-msa --demos data/take_kettle --episodes 54 \\
                  --out data/take_kettle-dagger1
    msarnn train --data data/take_kettle-dagger1 --out runs/take_kettle-dagger1 --config configs/...

Behaviour cloning trains on the expert's states only; a learner that drifts off them has never seen
how to recover (the compounding error DAgger, Ross et al. 2011, removes). In the twin the expert is
free, so each attempt a:
  1. draws a random layout from np.random.default_rng([seed, 17, a]): lateral start uniform in
     [−15, +15] cm, object placement uniform in [−5, +5] cm (the random_start scenarios' ranges),
     and a takeover step k uniform in [takeover_min, takeover_max];
  2. lets the LEARNER (a checkpoint) drive for steps 0 … k−1, in closed loop, from that start;
  3. hands over to the task's EXPERT at step k: the expert is reset there, so every phase plans from
     the state the learner left (sim.experts: a phase starts from the measured motor vector);
  4. keeps the episode when the expert completes the task, with metadata `label_from = k + 1`:
     R_{t} for t ≤ k follow the learner's actions, so they are inputs but not targets; from k + 1 on
     every R_t follows an expert action (msarnn.data masks the targets before `label_from`).
The output folder is the aggregate dataset D ∪ D_1: the demonstrations of `--demos` (hard links,
or copies across file systems, under their own names) plus the kept DAgger episodes
`episode_{100000 + a:06d}.npz` — or, for a round whose `--demos` is an earlier round's aggregate (a second
DAgger round), `episode_{200000 + a:06d}.npz` and so on (`round_offset`), so no round replaces another's
episodes. Disturbances never enter it: the nominal condition only, as in
collection. Resumable like `msarnn collect`: attempts are logged to `dagger_attempts.jsonl` (flushed),
and a restart with the same arguments skips what is recorded. World seeds: `episode_seed(seed, 100000 + a)`
(studies.collect) with the dagger seed (default 1, so the worlds differ from the demonstrations' seed 0).
Each attempt is a collection `Attempt` (episode spec × `Takeover` policy × episode writer) on the same
job loop as collection and sweeps (studies.collect.run_attempts), one worker.
"""
from __future__ import annotations

import json
import os
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dataio.dataset import DatasetError, episode_path, list_episodes, load_episode, read_meta
from dataio.atomic import atomic_write_text
from dataio.errors import InputError
from dataio.fingerprint import fingerprint_differences
from dataio.jsonl import repair_cut_line
from dataio.progress import progress
from sim.tasks import TASK_REGISTRY
from studies.collect import (HORIZON, SETTINGS_FILE, Attempt, EpisodeWriter, attempt_spec, checked_object_jitter,
                             run_attempts)

DAGGER_OFFSET = 100_000           # dagger attempt a is written as episode_{DAGGER_OFFSET + a}
ATTEMPTS_FILE = "dagger_attempts.jsonl"
DAGGER_SETTINGS = "dagger.json"
LATERAL_RANGE = (-0.15, 0.15)     # m, the random_start scenarios' start range
PLACEMENT_RANGE = (-0.05, 0.05)   # m, their placement range


def dagger_layout(attempt: int, seed: int, takeover: tuple[int, int]) -> tuple[float, float, int]:
    """(lateral start [m], object offset [m], takeover step k) of attempt `attempt`."""
    rng = np.random.default_rng([seed, 17, attempt])
    lateral = float(rng.uniform(*LATERAL_RANGE))
    placement = float(rng.uniform(*PLACEMENT_RANGE))
    k = int(rng.integers(takeover[0], takeover[1] + 1))
    return lateral, placement, k


class TakeoverPolicy:
    """The learner acts for steps 0 … k−1; at step k the expert is reset (it plans from the state it
    finds) and acts from then on. `acted` records who acted at each step ("learner" / "expert")."""

    def __init__(self, learner, expert, takeover_step: int) -> None:
        self.learner, self.expert, self.k = learner, expert, int(takeover_step)
        self.t = 0
        self.acted: list[str] = []

    def reset(self) -> None:
        self.learner.reset()
        self.t = 0
        self.acted = []

    def step(self, obs):
        if self.t == self.k:
            self.expert.reset()
        actor = self.learner if self.t < self.k else self.expert
        self.acted.append("learner" if self.t < self.k else "expert")
        self.t += 1
        return actor.step(obs)


@dataclass(frozen=True)
class Takeover:
    """The policy of a DAgger attempt, built in the worker (studies.rollout): the `learner` (a policy
    reference) for steps 0 … step−1, then the task's expert (TakeoverPolicy)."""

    learner: str
    step: int

    def make(self, world, base: Path | None = None) -> TakeoverPolicy:
        from studies.policies import make_policy

        return TakeoverPolicy(make_policy(self.learner, world, base), world.task.make_expert(), self.step)

    def __str__(self) -> str:
        return f"{self.learner}, then the expert from step {self.step}"


def _check_demos(demos: Path, task: str) -> list[Path]:
    """The demonstration files of `demos`, each one's metadata read and its task checked (before anything is written)."""
    files = list_episodes(demos)
    if not files:
        raise InputError(f"--demos {demos}: no episode_*.npz files; allowed: a dataset folder of `msarnn collect`")
    for f in files:
        meta = read_meta(f)
        if meta.get("task") != task:
            raise InputError(f"{f}: an episode of task {meta.get('task')!r}; --task is {task!r}")
    return files


def _link_demos(files: list[Path], out: Path) -> int:
    """Put the demonstrations into `out` (hard link, else copy); returns how many."""
    for f in files:
        target = out / f.name
        if target.exists():
            continue
        try:
            os.link(f, target)
        except OSError:
            shutil.copy2(f, target)
    return len(files)


def round_offset(files: list[Path]) -> int:
    """The episode index of attempt 0 of a round aggregated onto `files`: DAGGER_OFFSET for a round on
    demonstrations, the next multiple of DAGGER_OFFSET past the highest index already there for a round
    on an earlier round's aggregate (round 2 writes episode_2000xx, never over round 1's episode_1000xx)."""
    highest = max((int(f.stem.rsplit("_", 1)[1]) for f in files), default=-1)
    return DAGGER_OFFSET * max(1, highest // DAGGER_OFFSET + 1)


def _recorded(out: Path, offset: int = DAGGER_OFFSET) -> dict[int, bool]:
    done: dict[int, bool] = {}
    log = out / ATTEMPTS_FILE
    if log.exists():
        for line in log.read_bytes().decode("utf-8", "replace").splitlines():
            try:
                rec = json.loads(line)
                done[int(rec["attempt"])] = bool(rec["success"])
            except (json.JSONDecodeError, TypeError, KeyError, ValueError):  # a line cut by a kill
                continue
    for a, ok in list(done.items()):
        if ok:
            try:
                load_episode(episode_path(out, offset + a))
            except DatasetError:
                done.pop(a)  # logged as kept but its file is gone or broken: run it again
    return done


def _demo_object_jitter(settings_file: Path) -> float | None:
    """The demonstrations' `collect --object-jitter` (None: the task's nominal draw, or no collect.json)."""
    if not settings_file.is_file():
        return None
    try:
        value = json.loads(settings_file.read_bytes().decode("utf-8")).get("object_jitter")
    except (UnicodeDecodeError, json.JSONDecodeError, AttributeError) as e:
        raise InputError(f"{settings_file}: not a collection settings file ({e})") from None
    return checked_object_jitter(value, where=f"{settings_file}: object_jitter")


def dagger(task: str, policy: str, demos: str | Path, episodes: int, out: str | Path, seed: int = 1,
           takeover: tuple[int, int] = (10, 60), start_distance: float = 0.5, max_attempts_factor: float = 3.0,
           quiet: bool = False) -> dict:
    """One DAgger round (module docstring); returns a summary dict."""
    if task not in TASK_REGISTRY:
        raise InputError(f"--task {task!r}: allowed {sorted(TASK_REGISTRY)}")
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise InputError(f"--episodes {episodes!r}: allowed an integer >= 1")
    lo, hi = takeover
    if not (isinstance(lo, int) and isinstance(hi, int) and 1 <= lo <= hi < HORIZON):
        raise InputError(f"--takeover {lo} {hi}: allowed two integers 1 <= min <= max < {HORIZON}")
    demos, out = Path(demos), Path(out)
    if not demos.is_dir():
        raise InputError(f"--demos {demos}: not a folder; allowed: a dataset folder of `msarnn collect`")
    from studies.policies import check_policy

    try:  # the learner loads and was trained on this task, before anything is written
        check_policy(str(policy), task, where="--task")
    except FileNotFoundError as e:
        raise InputError(f"--policy: {e}") from None
    if out.resolve() == demos.resolve():
        raise InputError(f"--out {out}: must differ from --demos (the demonstrations are linked into it)")
    demo_settings = demos / SETTINGS_FILE
    settings = {"task": task, "policy": str(policy), "demos": str(demos.resolve()), "seed": seed,
                "takeover": [lo, hi], "start_distance": start_distance, "horizon": HORIZON}
    object_jitter = _demo_object_jitter(demo_settings)  # the takeovers' objects drawn as the demonstrations' were
    if object_jitter is not None:  # the key only when the demonstrations set it: older rounds' settings stay equal
        settings["object_jitter"] = object_jitter
    offset = round_offset(sorted(demos.glob("episode_*.npz")))  # an empty folder is named by _check_demos below
    if offset != DAGGER_OFFSET:  # a later round; a first round's settings stay as they were written
        settings["first_index"] = offset
    from studies.provenance import policy_fingerprint

    fingerprints = {"policy": policy_fingerprint(str(policy)), "expert": policy_fingerprint("expert")}
    sfile = out / DAGGER_SETTINGS
    if sfile.exists():
        try:
            old = json.loads(sfile.read_bytes().decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise InputError(f"{sfile}: not a DAgger settings file ({e}); use another --out") from None
        if not isinstance(old, dict):
            raise InputError(f"{sfile}: not a DAgger settings file (not a JSON object); use another --out")
        then_fps = old.pop("fingerprints", None)
        if old != settings:
            raise InputError(f"{out}: holds a DAgger round made with other settings "
                             f"({'; '.join(fingerprint_differences(old, settings))}); use another --out")
        if isinstance(then_fps, dict) and then_fps != fingerprints:  # the learner re-trained under the same path
            raise InputError(f"{out}: holds a DAgger round of another learner or expert "
                             f"({'; '.join(fingerprint_differences(then_fps, fingerprints))}); use another --out")
    elif out.is_dir() and any(out.iterdir()):
        raise InputError(f"{out}: not empty and holds no {DAGGER_SETTINGS}; use another --out")
    demo_files = _check_demos(demos, task)
    out.mkdir(parents=True, exist_ok=True)
    n_demos = _link_demos(demo_files, out)
    if demo_settings.exists() and not (out / SETTINGS_FILE).exists():
        shutil.copy2(demo_settings, out / SETTINGS_FILE)
    atomic_write_text(sfile, json.dumps(settings | {"fingerprints": fingerprints}, indent=2))
    repair_cut_line(out / ATTEMPTS_FILE, note=lambda line: print(f"[dagger] {line}", file=sys.stderr))
    done = _recorded(out, offset)
    kept = lambda: sum(done.values())  # noqa: E731
    max_attempts = int(np.ceil(episodes * max_attempts_factor)) + 5
    bar = progress(episodes, f"dagger {task}", initial=min(kept(), episodes), unit="ep", disable=quiet)
    t0 = time.perf_counter()

    def make_attempt(a: int) -> Attempt:
        lateral, placement, k = dagger_layout(offset - DAGGER_OFFSET + a, seed, (lo, hi))  # a later round: other layouts
        index = offset + a
        meta = {"source": "dagger", "learner": str(policy), "label_from": k + 1, "takeover_step": k,
                "lateral_offset": lateral, "object_offset": placement, "condition": "nominal"}
        return Attempt(a, attempt_spec(task, index, seed, start_distance, lateral, placement, object_jitter=object_jitter),
                       EpisodeWriter(str(out), index, seed, meta), policy=Takeover(str(policy), k),
                       log={"takeover_step": k, "lateral": lateral, "placement": placement})

    run_attempts(make_attempt, done, episodes, max_attempts, out / ATTEMPTS_FILE, 1, bar)
    bar.close()
    summary = {"task": task, "demonstrations": n_demos, "dagger_kept": kept(), "requested": episodes,
               "dagger_failed": sorted(a for a, ok in done.items() if not ok), "wall_s": round(time.perf_counter() - t0, 1),
               "out": str(out)}
    if kept() < episodes:
        summary["error"] = f"only {kept()} of {episodes} takeovers succeeded within {max_attempts} attempts"
        print(f"[dagger] {summary['error']}", file=sys.stderr)
    return summary
