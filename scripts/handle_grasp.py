#!/usr/bin/env python3
"""Where does open_microwave's gripper close on the handle? The TCP in the handle bar's frame, per episode.

    .venv/bin/python scripts/handle_grasp.py --run runs/eval/om-ship-validation \\
        --scenario scenarios/open_microwave/validation.toml

For each episode of an evaluation folder written with `msarnn eval --traces`, this finds the step at
which the observed fingers first close (an opening below `--closed` m after one above `--open`), puts
the TCP there by forward kinematics of the observed arm and base, and measures it in the closed
handle's bar frame (the episode's world rebuilt from the scenario file): depth = how far the TCP is
past the bar's axis towards the door (the expert: `GRASP_DEPTH`, +0.4 cm; the fingertips touch the
door at about +1.6 cm; below about −3 cm only the fingertips reach the bar), lateral = across the bar,
along = along it (0 = its centre, the bar is ±8 cm long). The last column is the door's largest
opening (degrees) over the episode's trace, if the trace records it, else the outcome.
The expert's own folder (`msarnn eval --policy expert`) is the reference.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from studies.traced_eval import closing_step, median_range, trace_motor  # noqa: E402


def in_bar_frame(tcp_world: np.ndarray, bar_p: np.ndarray, bar_r: np.ndarray) -> np.ndarray:
    """(3,) the TCP position in the bar frame as (depth, lateral, along): depth = +x of the bar frame
    (into the door: its -x points out of the door's face), lateral = its y, along = its z (the bar)."""
    return bar_r.T @ (np.asarray(tcp_world) - bar_p)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", required=True, type=Path, help="an open_microwave evaluation folder (with traces)")
    ap.add_argument("--scenario", required=True, type=Path, help="the scenario file it ran")
    ap.add_argument("--open", type=float, default=0.022, help="finger opening [m] that arms the check (0.022)")
    ap.add_argument("--closed", type=float, default=0.016, help="finger opening [m] that counts as closed (0.016)")
    ap.add_argument("--json", action="store_true", help="print the per-episode rows as JSON")
    args = ap.parse_args()
    if not 0.0 < args.closed < args.open <= 0.04:
        sys.exit(f"handle_grasp: need 0 < --closed < --open <= 0.04 m, got --closed {args.closed} --open {args.open}")

    from sim.episode import scenario_world
    from sim.kinematics import ArmKinematics
    from sim.tasks.open_microwave import OpenMicrowave
    from studies.traced_eval import TracedEvalError, traced_episodes

    try:
        records, scenario = traced_episodes(args.run, args.scenario, task=OpenMicrowave.name)
    except TracedEvalError as e:
        sys.exit(f"handle_grasp: {e}")
    kin = ArmKinematics()
    rows = []
    for r in records:
        try:
            motor = trace_motor(r)
        except TracedEvalError as e:
            sys.exit(f"handle_grasp: {e}")
        k = closing_step(motor, args.open, args.closed)
        stages = r.get("stages", {})
        row = {"episode": r["episode"], "success": bool(r["success"]), "insert": bool(stages.get("insert")),
               "closing_step": k}
        if k is not None:
            with scenario_world(scenario.episode(r["episode"]), render=False, visuals=False) as world:
                world.reset()
                bar_p, bar_r = world.task.handle_frame(0.0)
            tcp = kin.chain_to_world(kin.fk(motor[k, :7]), motor[k])[:3, 3]
            d, lat, along = in_bar_frame(tcp, bar_p, bar_r) * 100.0
            row.update(depth_cm=round(float(d), 2), lateral_cm=round(float(lat), 2), along_cm=round(float(along), 2))
        rows.append(row)
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    closed = [x for x in rows if x["closing_step"] is not None]
    print(f"{args.run}: {len(closed)} of {len(rows)} episodes close the gripper after opening it")
    print("| episodes | n | closing step | TCP depth past the bar's axis, cm | lateral, cm | along the bar, cm |")
    print("|---|---|---|---|---|---|")
    groups = (("pulled open", [x for x in closed if x["success"]]),
              ("inserted, not opened", [x for x in closed if x["insert"] and not x["success"]]),
              ("not inserted", [x for x in closed if not x["insert"]]))
    for name, group in groups:
        steps = [float(x["closing_step"]) for x in group]
        print(f"| {name} | {len(group)} | {median_range(steps)} | {median_range([x['depth_cm'] for x in group], signed=True)} | "
              f"{median_range([x['lateral_cm'] for x in group], signed=True)} | {median_range([x['along_cm'] for x in group], signed=True)} |")


if __name__ == "__main__":
    main()
