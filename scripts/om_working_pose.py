#!/usr/bin/env python3
"""Is open_microwave's lateral drive a function of what the cameras see?

    .venv/bin/python scripts/om_working_pose.py [--attempts 54] [--seed 0]

For the attempts of `msarnn collect --task open_microwave --seed S` (the taught layout), builds each
attempt's world (no physics steps, no rendering) and evaluates the working base pose by three rules:
turn to face the microwave (before 2026-12-22: base yaw = the door's heading, the closed handle at
WORK_OFFSET in that frame), keep the heading with the closed handle at WORK_OFFSET (2026-12-22 to
2026-12-25), and the expert's (`OpenMicrowaveExpert._work_base`: straight ahead, the arm reaches).
Prints, per rule, the largest and median spread of the lateral drive (working y − start y) inside one
start × placement cell, the residual of that drive after a linear fit on the handle's lateral place
relative to the start (what the images show), and the range of the working yaw. A residual of
centimetres is a drive the demonstrations take for reasons the images do not tell.
"""
from __future__ import annotations

import argparse

import numpy as np


def main() -> int:
    from robot_hal.interface import BASE_Y, BASE_YAW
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
            q0 = w.task.start_pose()
            face = np.array([*(p[:2] - rotation_z(h)[:2, :2] @ np.asarray(WORK_OFFSET)), h])
            keep = np.array([*(p[:2] - np.asarray(WORK_OFFSET)), float(q0[BASE_YAW])])
            new = w.task.make_expert()._work_base(q0)
        y0 = float(q0[BASE_Y])
        rows.append((a % 3, (a // 3) % 3, p[1] - y0, face[1] - y0, keep[1] - y0, new[1] - y0, face[2], keep[2], new[2]))
    rows = np.array(rows)
    fit = np.column_stack([rows[:, 2], np.ones(len(rows))])
    for name, col in (("face the microwave (before 2026-12-22)", 3), ("keep the heading, the handle at WORK_OFFSET (2026-12-22 to 12-25)", 4),
                      ("straight ahead, the arm reaches (the expert)", 5)):
        spreads = [np.ptp(rows[(rows[:, 0] == s) & (rows[:, 1] == q), col]) for s in range(3) for q in range(3)]
        coef, *_ = np.linalg.lstsq(fit, rows[:, col], rcond=None)
        res = rows[:, col] - fit @ coef
        print(f"{name}: lateral drive spread inside a cell max {max(spreads) * 100:.1f} cm "
              f"(median {np.median(spreads) * 100:.1f}); residual after a fit on the handle's lateral place "
              f"std {res.std() * 100:.2f} cm, max {np.abs(res).max() * 100:.1f} cm; working yaw range {np.ptp(rows[:, col + 3]):.2f} rad")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
