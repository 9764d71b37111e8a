#!/usr/bin/env python3
"""Does the base stop where the object is? Its travel at the grasp against the object's place.

    .venv/bin/python scripts/reach_gain.py --run runs/eval/om-square-validation \\
        --scenario scenarios/open_microwave/validation.toml

For each episode of an evaluation folder written with `msarnn eval --traces`: the first step whose
commanded finger opening falls below `--closed` (the grasp), the base's travel from the start to
there in the start frame (forward, lateral), and the task's first keypoint (the handle, the cup) in
the same frame, from the episode's world rebuilt from the scenario file (the traces do not hold the
objects' places). A least-squares line per axis: slope 1 = the base follows the object as far as it
moves (the experts do), 0 = it stops at the same place whatever; the residual std is what the line
leaves. Run on an expert's folder for the reference (`msarnn eval --policy expert`).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

FINGER_TARGET = 7  # motor index of the left finger's opening [m] (robot_hal.interface.FINGERS)


def grasp_step(target: np.ndarray, closed: float) -> int | None:
    """target (T, D) commanded motors → the first step whose finger opening is below `closed`, or None."""
    below = np.flatnonzero(np.asarray(target)[:, FINGER_TARGET] < closed)
    return int(below[0]) if len(below) else None


def gain(obj: np.ndarray, travel: np.ndarray) -> tuple[float, float]:
    """obj, travel (E,) one axis over E episodes → (slope of travel on obj, residual std)."""
    obj, travel = np.asarray(obj, np.float64), np.asarray(travel, np.float64)
    if len(obj) < 3 or obj.std() < 1e-9:
        return float("nan"), float("nan")
    a = np.c_[obj - obj.mean(), np.ones_like(obj)]
    coef = np.linalg.lstsq(a, travel, rcond=None)[0]
    return float(coef[0]), float((travel - a @ coef).std())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", required=True, type=Path, help="an evaluation folder (episodes.jsonl with traces)")
    ap.add_argument("--scenario", required=True, type=Path, help="the scenario file it ran")
    ap.add_argument("--closed", type=float, default=0.02, help="finger opening [m] that counts as closing (0.02)")
    args = ap.parse_args()

    from robot_hal.odometry import to_start_frame
    from sim.episode import scenario_world
    from studies.traced_eval import TracedEvalError, traced_episodes

    try:
        records, scenario = traced_episodes(args.run, args.scenario)
    except TracedEvalError as e:
        sys.exit(f"reach_gain: {e}")
    rows = []
    for r in records:
        z = np.load(r["trace"])
        k = grasp_step(z["target"], args.closed)
        if k is None:
            continue
        start = z["motor"][0, 9:12]
        base = to_start_frame(z["motor"][k], start)[9:11]
        with scenario_world(scenario.episode(r["episode"]), render=False) as world:
            kp = world.task.keypoints()[0]
        obj = to_start_frame(np.r_[np.zeros(9), kp[0], kp[1], 0.0, 0.0], start)[9:11]
        rows.append((r["episode"], bool(r["success"]), *obj, *base))
    if len(rows) < 3:
        sys.exit(f"reach_gain: {args.run}: {len(rows)} episodes close the fingers; at least 3 are needed")
    a = np.array([row[2:] for row in rows])
    print(f"{args.run}: {len(rows)} of {len(records)} episodes close the fingers "
          f"({sum(row[1] for row in rows)} of them succeed)")
    for name, i in (("forward", 0), ("lateral", 1)):
        slope, res = gain(a[:, i], a[:, 2 + i])
        print(f"  {name}: base travel against the object's place, slope {slope:.2f}, residual std {res * 100:.1f} cm "
              f"(object spread {a[:, i].std() * 100:.1f} cm)")


if __name__ == "__main__":
    main()
