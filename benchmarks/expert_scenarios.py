#!/usr/bin/env python3
"""The scripted expert on every episode of every scenario file of a task (physics only, no rendering).

    .venv/bin/python benchmarks/expert_scenarios.py --task take_kettle
    .venv/bin/python benchmarks/expert_scenarios.py --task place_coffee --files scenarios/place_coffee/nominal.toml

Each episode is `load_scenario(file).episode(i)`, built with its visual conditions (distractors
included) but not rendered: the expert reads the privileged state, so success does not depend on
the images. Prints k/n per file with the failed episode indices and the wall time, then the total.
The target (issue 20): ≥ 98% on every scenario file.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    from sim.episode import run_task_episode, scenario_world
    from sim.tasks import TASK_REGISTRY
    from studies.scenario_file import load_scenario

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", required=True, choices=sorted(TASK_REGISTRY))
    ap.add_argument("--files", nargs="*", help="scenario files (default: every scenarios/TASK/*.toml)")
    args = ap.parse_args()
    files = args.files or sorted(str(p) for p in (ROOT / "scenarios" / args.task).glob("*.toml"))
    total = ok_total = 0
    for f in files:
        scenario = load_scenario(f)
        if scenario.task != args.task:
            print(f"{f}: a scenario of task {scenario.task!r}, not {args.task!r}", file=sys.stderr)
            return 2
        t0, ok, fails = time.perf_counter(), 0, []
        for i in range(scenario.episodes):
            spec = scenario.episode(i)
            with scenario_world(spec, render=False, visuals=True) as world:
                episode = run_task_episode(world, world.task.make_expert(), spec.horizon)
            ok += episode.success
            if not episode.success:
                fails.append(i)
        total, ok_total = total + scenario.episodes, ok_total + ok
        print(f"{f}: {ok}/{scenario.episodes} ({100 * ok / scenario.episodes:.1f}%), failed episodes {fails}, "
              f"{time.perf_counter() - t0:.0f} s", flush=True)
    print(f"{args.task}: {ok_total}/{total} over {len(files)} files")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
