"""Closed-loop rollout benchmark: wall time of a 150-step episode (expert; MSARNN checkpoint when given)
beside the rendering floor (300 stereo-eye renders at 256×128) measured in the same run, and sweep
throughput with 1 and 2 workers.

    .venv/bin/python benchmarks/bench_rollout.py [--checkpoint checkpoints/place_coffee/msa] [--task place_coffee]
        [--repeats 3] [--sweep-episodes 4]

Prints medians. The machine is shared and noisy: compare figures from one run as ratios.
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from studies.rollout import run_scenario_episode
from studies.scenario import PolicyRef, Sweep, load_scenario
from studies.sweep import run_sweep
from sim.world import World, WorldConfig

ROOT = Path(__file__).resolve().parents[1]


def rendering_floor(task: str, n: int = 300) -> float:
    """Seconds for n single-eye renders at 256×128 in the task's world (150 steps × 2 eyes)."""
    with World(WorldConfig(task=task, seed=0)) as w:
        w.reset()
        t0 = time.perf_counter()
        for _ in range(n // 2):
            w.robot.observe()
        return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="place_coffee")
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sweep-episodes", type=int, default=4)
    args = ap.parse_args()
    scn = load_scenario(ROOT / "scenarios" / args.task / "nominal.toml")
    spec = scn.episode(0)
    floor = [rendering_floor(args.task) for _ in range(args.repeats)]
    print(f"rendering floor, 300 renders 256x128 (TinyRenderer): median {statistics.median(floor):.2f} s")
    rows = {"expert (no rendering)": ("expert", None)}
    for label, (ref, video) in rows.items():
        ts = [run_scenario_episode(spec, ref)["duration_s"] for _ in range(args.repeats)]
        print(f"150-step episode, {label}: median {statistics.median(ts):.2f} s")
    # the expert with rendering on, as a learned policy would see it (video path forces rendering)
    with tempfile.TemporaryDirectory() as d:
        ts = [run_scenario_episode(spec, "expert", video_path=Path(d) / f"{i}.mp4")["duration_s"] for i in range(args.repeats)]
    print(f"150-step episode, expert with rendering + video: median {statistics.median(ts):.2f} s")
    if args.checkpoint:
        ts, lat = [], []
        for _ in range(args.repeats):
            rec = run_scenario_episode(spec, args.checkpoint)
            ts.append(rec["duration_s"])
            lat.append(rec["latency_ms"]["p50"])
        print(f"150-step episode, MSARNN {args.checkpoint}: median {statistics.median(ts):.2f} s "
              f"(policy step p50 {statistics.median(lat):.2f} ms)")
    for workers in (1, 2):
        sweep = Sweep(path=scn.path, name="bench", description="", scenarios=(scn.with_episodes(args.sweep_episodes),),
                      policies=(PolicyRef(name="p", path=args.checkpoint or "expert"),))
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            run_sweep(sweep, d, workers=workers, quiet=True)
            dt = time.perf_counter() - t0
        print(f"sweep throughput, {workers} worker(s), {args.sweep_episodes} episodes of "
              f"{'MSARNN' if args.checkpoint else 'expert'}: {args.sweep_episodes / dt * 60:.1f} episodes/min")


if __name__ == "__main__":
    main()
