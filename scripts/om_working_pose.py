#!/usr/bin/env python3
"""Is open_microwave's working base pose a function of what the cameras see?

    .venv/bin/python scripts/om_working_pose.py [--attempts 54] [--seed 0]

For the attempts of `msarnn collect --task open_microwave --seed S` (the taught layout), builds each
attempt's world (no physics steps, no rendering) and evaluates the expert's working base pose by two
rules: the one before 2026-12-22 (turn to face the microwave: base yaw = the door's heading, the closed
handle at WORK_OFFSET in that frame) and the expert's (`OpenMicrowaveExpert._work_base`: keep the
robot's heading). Prints, per rule, the largest and median spread of the working base's lateral place
inside one start × placement cell, the residual of that place after a linear fit on the handle's
lateral place (what the images show), and the range of the working yaw. A residual of centimetres is
a drive the demonstrations take for reasons the images do not tell.
"""
from __future__ import annotations

import argparse

import numpy as np


def main() -> int:
    from robot_hal.interface import BASE_YAW
    from sim.episode import scenario_world
    from sim.experts import heading, rotation_z
    from sim.tasks.open_microwave import WORK_OFFSET
    from studies.collect import attempt_layout, attempt_spec

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--attempts", type=int, default=54)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    if args.attempts < 9:
        ap.error(f"--attempts {args.attempts}: allowed >= 9 (every start x placement cell once)")
    rows = []
    for a in range(args.attempts):
        spec = attempt_spec("open_microwave", a, args.seed, 0.5, *attempt_layout(a))
        with scenario_world(spec, render=False, visuals=False) as w:
            w.reset()
            p, r = w.task.handle_frame(0.0)
            h = heading(r)
            old = np.array([*(p[:2] - rotation_z(h)[:2, :2] @ np.asarray(WORK_OFFSET)), h])
            new = w.task.make_expert()._work_base(float(w.task.start_pose()[BASE_YAW]))
        rows.append((a % 3, (a // 3) % 3, p[1], old[1], new[1], old[2], new[2]))
    rows = np.array(rows)
    fit = np.column_stack([rows[:, 2], np.ones(len(rows))])
    for name, col in (("face the microwave (before 2026-12-22)", 3), ("keep the heading (the expert)", 4)):
        spreads = [np.ptp(rows[(rows[:, 0] == s) & (rows[:, 1] == q), col]) for s in range(3) for q in range(3)]
        coef, *_ = np.linalg.lstsq(fit, rows[:, col], rcond=None)
        res = rows[:, col] - fit @ coef
        print(f"{name}: lateral working place spread inside a cell max {max(spreads) * 100:.1f} cm "
              f"(median {np.median(spreads) * 100:.1f}); residual after a fit on the handle's lateral place "
              f"std {res.std() * 100:.2f} cm, max {np.abs(res).max() * 100:.1f} cm; working yaw range {np.ptp(rows[:, col + 2]):.2f} rad")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
