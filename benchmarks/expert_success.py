#!/usr/bin/env python3
"""Measure a task's scripted-expert success per stage over seeded episodes (physics only, no rendering).

    .venv/bin/python benchmarks/expert_success.py --task place_coffee --episodes 100 --workers 2
    .venv/bin/python benchmarks/expert_success.py --task take_kettle --episodes 20 --lateral -0.075 0.075
    .venv/bin/python benchmarks/expert_success.py --task take_kettle --episodes 10 --start-distance 1.5

Episode i uses WorldConfig(seed = seed0 + i) and the lateral start offset lateral[i % len(lateral)]
(default: the three taught positions sim.tasks.TAUGHT_LATERAL); the horizon defaults to 150 steps
for a 0.5 m start, +50 per further 0.5 m (200 at 1.0 m, 250 at 1.5 m), as the scenarios use.
Prints, per stage, k/n and the rate; the seeds of the failed episodes with the stage flags and the
expert's last phase; clipped steps and IK failures; wall time per episode. `--out FILE` also writes
the per-episode rows as JSON (atomically).
"""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path


def default_horizon(start_distance: float) -> int:
    return 150 + int(math.ceil(max(0.0, start_distance - 0.5) / 0.5 - 1e-9)) * 50


@contextlib.contextmanager
def _quiet_stdout():
    """Silence the C-level stdout (PyBullet prints a line at every connect) for the block."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def run_one(args: tuple) -> dict:
    task, seed, lateral, distance, horizon, overrides = args
    from sim.episode import run_task_episode
    from sim.tasks import TaskConfig
    from sim.world import World, WorldConfig

    cfg = TaskConfig(start_distance=distance, lateral_offset=lateral, **overrides)
    t0 = time.perf_counter()
    with _quiet_stdout():
        world = World(WorldConfig(task=task, seed=seed, task_config=cfg, render=False))
    with world:
        expert = world.task.make_expert()
        phases: list[str] = []

        def on_step(t, obs, action, res, flags):
            phase = action.info.get("phase")
            if not phases or phases[-1] != phase:
                phases.append(phase)

        result = run_task_episode(world, expert, horizon, on_step=on_step)
        row = {
            "seed": seed, "lateral": lateral, "start_distance": distance, "horizon": horizon,
            "stages": result.stages(), "success": result.success,
            "clipped_steps": result.log.n_clipped, "ik_failures": int(getattr(getattr(expert, "ctx", None), "ik_failures", 0)),
            "last_phase": phases[-1] if phases else None, "wall_s": time.perf_counter() - t0,
        }
    return row


def main(argv: list[str] | None = None) -> int:
    from sim.tasks import TASK_NAMES, TAUGHT_LATERAL

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", required=True, choices=TASK_NAMES)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed0", type=int, default=0, help="seed of the first episode (default 0)")
    ap.add_argument("--workers", type=int, default=1, help="parallel processes (default 1)")
    ap.add_argument("--lateral", type=float, nargs="+", default=list(TAUGHT_LATERAL), help="lateral offsets to cycle (m)")
    ap.add_argument("--start-distance", type=float, default=0.5, help="m behind the working pose (default 0.5)")
    ap.add_argument("--horizon", type=int, default=None, help="control steps (default from the start distance)")
    ap.add_argument("--position-jitter", type=float, default=None, help="TaskConfig.position_jitter (m)")
    ap.add_argument("--yaw-jitter", type=float, default=None, help="TaskConfig.yaw_jitter (rad)")
    ap.add_argument("--size-scale", type=float, default=None, help="TaskConfig.size_scale")
    ap.add_argument("--out", type=Path, default=None, help="write per-episode rows as JSON here")
    a = ap.parse_args(argv)
    if a.episodes < 1 or a.workers < 1:
        ap.error("--episodes and --workers must be >= 1")
    overrides = {k: v for k, v in (("position_jitter", a.position_jitter), ("yaw_jitter", a.yaw_jitter),
                                   ("size_scale", a.size_scale)) if v is not None}
    horizon = a.horizon or default_horizon(a.start_distance)
    jobs = [(a.task, a.seed0 + i, a.lateral[i % len(a.lateral)], a.start_distance, horizon, overrides)
            for i in range(a.episodes)]
    t0 = time.perf_counter()
    if a.workers == 1:
        rows = [run_one(j) for j in jobs]
    else:
        with ProcessPoolExecutor(max_workers=a.workers) as pool:
            rows = list(pool.map(run_one, jobs))
    wall = time.perf_counter() - t0

    n = len(rows)
    print(f"task {a.task}: {n} episodes, seeds {a.seed0}..{a.seed0 + n - 1}, lateral {a.lateral}, "
          f"start {a.start_distance} m, horizon {horizon}, overrides {overrides or 'none'}")
    for stage in rows[0]["stages"]:
        k = sum(r["stages"][stage] for r in rows)
        print(f"  {stage:>8}: {k}/{n} = {100.0 * k / n:.1f}%")
    failed = [r for r in rows if not r["success"]]
    for r in failed:
        print(f"  FAILED seed {r['seed']} lateral {r['lateral']}: {r['stages']} last phase {r['last_phase']}")
    print(f"  clipped steps {sum(r['clipped_steps'] for r in rows)}, IK failures {sum(r['ik_failures'] for r in rows)}; "
          f"{sum(r['wall_s'] for r in rows) / n:.2f} s per episode, {wall:.1f} s wall")
    if a.out is not None:
        from dataio.atomic import atomic_write_text  # the mode the umask gives (mkstemp's is 0600)

        atomic_write_text(a.out, json.dumps({"args": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(a).items()},
                                             "rows": rows}, indent=1))
    return 0 if not failed else 1


if __name__ == "__main__":
    sys.exit(main())
