#!/usr/bin/env python3
"""How far off may open_microwave's reach be? The expert's grasp and pull against a displaced plan.

    .venv/bin/python scripts/om_grasp_tolerance.py --axis depth --errors=-0.03,-0.02,0,0.02,0.03,0.04 --seeds 4

For each error e the expert plans its whole episode (drive, approach, grasp, pull about the hinge) for a
microwave displaced by e from where it really is — as a policy that does not read that displacement acts
for the microwave it expects — and the episode runs in the twin (physics only, no rendering). Axis
`depth`: along the robot's heading, e > 0 = the hand stops short of the bar by e; `lateral`: sideways.
Prints per error how many episodes inserted (fingers on the bar) and pulled the door open.
`--grasp-depth` / `--opening` try another grasp (the TCP's place past the bar's axis, the fingers'
opening before the close; defaults: the expert's).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


class DisplacedTask:
    """The task as an expert that mislocates the microwave by `delta` (3,) world metres sees it: every frame
    it plans from (handle, door, hinge) displaced; everything else (door angle, stages) the real task's."""

    def __init__(self, task, delta: np.ndarray) -> None:
        self._task, self._delta = task, np.asarray(delta, dtype=np.float64)

    def __getattr__(self, name):
        return getattr(self._task, name)

    def _link_frame(self, link: int):
        p, r = self._task._link_frame(link)
        return p + self._delta, r

    def handle_frame(self, angle: float | None = None):
        p, r = self._task.handle_frame(angle)
        return p + self._delta, r

    def hinge_axis(self):
        p, a = self._task.hinge_axis()
        return p + self._delta, a


def parse_errors(text: str) -> list[float]:
    try:
        errors = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"--errors {text!r}: allowed a comma-separated list of metres, e.g. -0.02,0,0.02") from None
    if not errors or any(not math.isfinite(e) or abs(e) > 0.2 for e in errors):
        raise ValueError(f"--errors {text!r}: allowed finite metres within ±0.2")
    return errors


def run(axis: str, error: float, seed: int) -> tuple[bool, bool, float]:
    """(inserted, pulled open, final door angle [deg]) of one episode with the plan displaced by `error`."""
    from sim.episode import run_task_episode
    from sim.tasks.open_microwave import OpenMicrowaveExpert
    from sim.world import World, WorldConfig

    with World(WorldConfig(task="open_microwave", seed=seed, render=False)) as world:
        world.reset()
        delta = np.zeros(3)
        delta[0 if axis == "depth" else 1] = -error  # the plan's microwave nearer by e: the hand stops e short
        expert = OpenMicrowaveExpert(world.task)
        expert.task = DisplacedTask(world.task, delta)
        expert.reset()
        ep = run_task_episode(world, expert, horizon=150)
        return bool(ep.final_flags[0]), ep.success, math.degrees(world.task.door_angle())


def main() -> int:
    import sim.tasks.open_microwave as om

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--axis", choices=("depth", "lateral"), default="depth")
    ap.add_argument("--errors", default="-0.03,-0.02,-0.01,0,0.01,0.02,0.03,0.04",
                    help="metres, comma-separated; a list that starts with a minus as --errors=-0.02,0")
    ap.add_argument("--seeds", type=int, default=4, help="episodes per error (world seeds 0..N-1)")
    ap.add_argument("--grasp-depth", type=float, default=om.GRASP_DEPTH, help=f"m (the expert's {om.GRASP_DEPTH})")
    ap.add_argument("--opening", type=float, default=om.PREGRASP_OPENING, help=f"m per finger (the expert's {om.PREGRASP_OPENING})")
    args = ap.parse_args()
    try:
        errors = parse_errors(args.errors)
    except ValueError as e:
        ap.error(str(e))
    if args.seeds < 1:
        ap.error(f"--seeds {args.seeds}: allowed >= 1")
    if not 0.013 <= args.opening <= 0.04:
        ap.error(f"--opening {args.opening}: allowed 0.013..0.04 m per finger (the bar's radius is 12 mm; the joint's limit 40 mm)")
    if not -0.02 <= args.grasp_depth <= 0.03:
        ap.error(f"--grasp-depth {args.grasp_depth}: allowed -0.02..0.03 m past the bar's axis")
    om.GRASP_DEPTH, om.PREGRASP_OPENING = args.grasp_depth, args.opening
    print(f"open_microwave grasp tolerance, axis {args.axis}: TCP {args.grasp_depth * 100:+.1f} cm past the bar's axis, "
          f"fingers {args.opening * 100:.1f} cm open, {args.seeds} episodes per error")
    print("| error, cm | inserted | pulled open | door at the end, degrees |")
    print("|---|---|---|---|")
    for e in errors:
        rows = [run(args.axis, e, s) for s in range(args.seeds)]
        print(f"| {e * 100:+.1f} | {sum(r[0] for r in rows)}/{len(rows)} | {sum(r[1] for r in rows)}/{len(rows)} | "
              f"{', '.join(f'{r[2]:.0f}' for r in rows)} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
