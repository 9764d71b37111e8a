"""Collect expert demonstrations: `msarnn collect --task TASK --episodes N --out DIR [--workers K] [--seed S]`.

Attempt a = 0, 1, 2, ... runs the task's scripted expert in the nominal visual condition from the
taught lateral start `TAUGHT_LATERAL[a % 3]` at `start_distance` (0.5 m), with world seed
`episode_seed(seed, a)`. Successful attempts (final stage reached) are written as
`DIR/episode_{a:06d}.npz` (sim.dataset, atomic); every attempt — kept or not — is appended to
`DIR/attempts.jsonl` (flushed) so failures are counted and reported. The dataset is the N
successful attempts with the smallest indices, whatever the number of workers, so the same seed
gives the same dataset. A killed collection restarted with the same arguments skips the attempts
already recorded (files on disk or lines in attempts.jsonl) and continues: nothing is lost and no
half-written episode remains (writes go to a temporary file first).

As in the paper, demonstrations come from the taught starts and the nominal condition only: visual
disturbances, unseen starts and longer start distances are for evaluation, never training data.
"""
from __future__ import annotations

import json
import multiprocessing as mp
import os
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.dataset import SCHEMA_VERSION, Episode, episode_path, list_episodes, write_episode
from sim.progress import progress
from sim.tasks import TASK_REGISTRY, TAUGHT_LATERAL, TaskConfig

HORIZON = 150
ATTEMPTS_FILE = "attempts.jsonl"
SETTINGS_FILE = "collect.json"


def episode_seed(seed: int, attempt: int) -> int:
    """The world seed of attempt `attempt` in a collection seeded with `seed` (stable across versions)."""
    return int(np.random.SeedSequence([seed, attempt]).generate_state(1)[0])


def package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("stereo-msarnn")
    except PackageNotFoundError:  # running from a source tree without installation
        return "0+unknown"


@dataclass(frozen=True)
class AttemptResult:
    attempt: int
    seed: int
    success: bool
    stages: dict
    n_clipped: int
    n_refused: int
    wall_s: float


def run_attempt(task: str, attempt: int, seed: int, out_dir: str, start_distance: float = 0.5,
                horizon: int = HORIZON) -> AttemptResult:
    """Run one expert attempt (rendering on); write its episode file when it succeeds."""
    from sim.episode import run_task_episode
    from sim.world import World, WorldConfig

    t0 = time.perf_counter()
    wseed = episode_seed(seed, attempt)
    cfg = TaskConfig(start_distance=start_distance, lateral_offset=TAUGHT_LATERAL[attempt % len(TAUGHT_LATERAL)])
    lefts, rights, motors, targets, stages = [], [], [], [], []

    def record(t, obs, action, res, flags):
        lefts.append(obs.left)
        rights.append(obs.right)
        motors.append(obs.motor)
        targets.append(action.target)
        stages.append(flags)

    with World(WorldConfig(task=task, seed=wseed, task_config=cfg)) as world:
        ep = run_task_episode(world, world.task.make_expert(), horizon, on_step=record)
        settings = world.task.settings()
    if ep.success:
        meta = {
            "schema_version": SCHEMA_VERSION,
            "package_version": package_version(),
            "task": task,
            "seed": wseed,
            "collection_seed": seed,
            "attempt": attempt,
            "stage_names": list(ep.stage_names),
            "control_rate_hz": 10.0,
            "task_settings": settings,
            "success": True,
            "condition": "nominal",
        }
        write_episode(
            episode_path(out_dir, attempt),
            Episode(np.stack(lefts), np.stack(rights), np.stack(motors), np.stack(targets), np.stack(stages), meta),
        )
    return AttemptResult(attempt, wseed, ep.success, ep.stages(), ep.log.n_clipped, ep.log.n_refused,
                         time.perf_counter() - t0)


def _recorded(out: Path) -> dict[int, bool]:
    """Attempt index -> success, from attempts.jsonl and the episode files on disk."""
    done: dict[int, bool] = {}
    log = out / ATTEMPTS_FILE
    if log.exists():
        for line in log.read_text().splitlines():
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:  # a line cut by a kill; that attempt simply runs again
                continue
            done[int(rec["attempt"])] = bool(rec["success"])
    for f in out.glob("episode_*.npz"):
        done[int(f.stem.split("_")[1])] = True
    return done


def collect(task: str, episodes: int, out: str | Path, workers: int = 1, seed: int = 0,
            start_distance: float = 0.5, max_attempts_factor: float = 2.0, quiet: bool = False) -> dict:
    """Collect `episodes` successful expert demonstrations of `task` into `out`; returns a summary dict."""
    if task not in TASK_REGISTRY:
        raise ValueError(f"--task {task!r}: allowed {sorted(TASK_REGISTRY)}")
    if episodes < 1:
        raise ValueError(f"--episodes {episodes}: must be >= 1")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    settings = {"task": task, "seed": seed, "start_distance": start_distance, "horizon": HORIZON}
    sfile = out / SETTINGS_FILE
    if sfile.exists():
        old = json.loads(sfile.read_text())
        if {k: old.get(k) for k in settings} != settings:
            raise ValueError(f"{out}: holds a collection made with {old}; asked for {settings}. Use another --out.")
    else:
        sfile.write_text(json.dumps(settings, indent=2))
    done = _recorded(out)
    max_attempts = int(np.ceil(episodes * max_attempts_factor)) + 5

    def successes() -> int:
        return sum(1 for ok in done.values() if ok)

    bar = progress(episodes, f"collect {task}", initial=min(successes(), episodes), unit="ep", disable=quiet)
    t0 = time.perf_counter()
    next_attempt = 0
    with open(out / ATTEMPTS_FILE, "a") as log, ProcessPoolExecutor(
        max_workers=max(1, workers), mp_context=mp.get_context("spawn")
    ) as pool:
        running = {}
        while True:
            # keep the pool busy while recorded + running attempts might still fall short of `episodes`
            while len(running) < max(1, workers) and successes() + len(running) < episodes and next_attempt < max_attempts:
                if next_attempt not in done:
                    fut = pool.submit(run_attempt, task, next_attempt, seed, str(out), start_distance)
                    running[fut] = next_attempt
                next_attempt += 1
            if not running:
                break
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                running.pop(fut)
                r = fut.result()
                done[r.attempt] = r.success
                log.write(json.dumps(r.__dict__) + "\n")
                log.flush()
                os.fsync(log.fileno())
                if r.success:
                    bar.set_postfix_str(f"attempt {r.attempt} ok ({r.wall_s:.1f}s)", refresh=False)
                    bar.update(1)
                else:  # shown at once: failures are rare and worth a line
                    bar.set_postfix_str(f"attempt {r.attempt} FAILED {r.stages}")
    bar.close()
    # the dataset is the `episodes` successful attempts with the smallest indices
    kept = sorted(a for a, ok in done.items() if ok)
    for extra in kept[episodes:]:
        episode_path(out, extra).unlink(missing_ok=True)
    kept = kept[:episodes]
    failed = sorted(a for a, ok in done.items() if not ok and (not kept or a < kept[-1]))
    summary = {
        "task": task, "kept": len(kept), "requested": episodes, "failed_attempts": failed,
        "attempts": len(kept) + len(failed), "wall_s": round(time.perf_counter() - t0, 1), "out": str(out),
    }
    if len(kept) < episodes:
        summary["error"] = f"only {len(kept)} of {episodes} attempts succeeded within {max_attempts} attempts"
    return summary


def check_dataset(data_dir: str | Path) -> list[str]:
    """Validate every episode file in a folder; returns the list of problems (empty when all good)."""
    from sim.dataset import DatasetError, load_episode

    problems = []
    for f in list_episodes(data_dir):
        try:
            load_episode(f)
        except DatasetError as e:
            problems.append(str(e))
    return problems
