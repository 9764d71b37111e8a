#!/usr/bin/env python3
"""Where does retrieve_clothing's gripper close? The pinch point's height above the cloth, per episode.

    .venv/bin/python scripts/pinch_height.py --run runs/eval/rc-fr1-validation \\
        --scenario scenarios/retrieve_clothing/validation.toml

The twin's cloth grip (sim.tasks.retrieve_clothing.ClothGrip) anchors the cloth when both fingers close
below GRIP_CLOSED_OPENING and the cloth's surface lies within GRIP_SURFACE_DISTANCE (1.8 cm) of the pinch
point, 1.2 cm above the fingertips: on a flat cloth the fingertips must come within ~6 mm of it. For each
episode of an evaluation folder written with `msarnn eval --traces`, this finds the step at which the
observed fingers first close (after having been open), puts the pinch point there by forward kinematics
of the observed arm and base, and measures against the episode's cloth as it settled (the world rebuilt
from the scenario file; the traces do not hold the cloth): its height above the expert's grasp node
(`RetrieveClothingExpert.grasp_point`), its distance to the cloth's surface, and how far it had risen
over the `--window` steps before (a gripper that lifts while it closes). The expert's own folder
(`msarnn eval --policy expert`) is the reference: 1.0–1.3 cm, rise 0.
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

def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", required=True, type=Path, help="a retrieve_clothing evaluation folder (with traces)")
    ap.add_argument("--scenario", required=True, type=Path, help="the scenario file it ran")
    ap.add_argument("--window", type=int, default=6, help="steps before the closing for the rise (6)")
    ap.add_argument("--json", action="store_true", help="print the per-episode rows as JSON")
    args = ap.parse_args()
    if args.window < 1:
        sys.exit(f"pinch_height: --window must be ≥ 1, got {args.window}")

    from sim.episode import scenario_world
    from sim.kinematics import ArmKinematics
    from sim.tasks import retrieve_clothing as rc
    from studies.traced_eval import TracedEvalError, traced_episodes

    try:
        records, scenario = traced_episodes(args.run, args.scenario, task=rc.RetrieveClothing.name)
    except TracedEvalError as e:
        sys.exit(f"pinch_height: {e}")
    kin = ArmKinematics()
    tri = rc.cloth_triangles(rc.CLOTH_GRID)

    def pinch_point(m: np.ndarray) -> np.ndarray:
        pose = kin.chain_to_world(kin.fk(m[:7]), m)
        return pose[:3, 3] + rc.GRIP_PINCH_DEPTH * pose[:3, 2]

    rows = []
    for r in records:
        try:
            motor = trace_motor(r)
        except TracedEvalError as e:
            sys.exit(f"pinch_height: {e}")
        k = closing_step(motor, rc.GRIP_OPEN_OPENING, rc.GRIP_CLOSED_OPENING)
        row = {"episode": r["episode"], "success": bool(r["success"]), "grasp": bool(r["stages"].get("grasp")),
               "closing_step": k}
        if k is not None:
            with scenario_world(scenario.episode(r["episode"]), render=False) as world:
                grasp = rc.RetrieveClothingExpert(world.task).grasp_point()
                nodes = world.task.nodes()
            p = pinch_point(motor[k])
            lowest = min(pinch_point(motor[t])[2] for t in range(max(0, k - args.window), k + 1))
            surface = rc.point_triangle_distance(p, nodes[tri[:, 0]], nodes[tri[:, 1]], nodes[tri[:, 2]]).min()
            row.update(above_grasp_cm=round(float(p[2] - grasp[2]) * 100, 2),
                       to_surface_cm=round(float(surface) * 100, 2), rise_cm=round(float(p[2] - lowest) * 100, 2),
                       beside_grasp_cm=round(float(np.linalg.norm(p[:2] - grasp[:2])) * 100, 2))
        rows.append(row)
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    closed = [row for row in rows if row["closing_step"] is not None]
    print(f"{args.run}: {len(closed)} of {len(rows)} episodes close the gripper; the cloth is caught within "
          f"{rc.GRIP_SURFACE_DISTANCE * 100:.1f} cm of the pinch point")
    print("| episodes | n | pinch above the grasp node, cm | to the cloth's surface, cm | risen over the "
          f"last {args.window} steps, cm |")
    print("|---|---|---|---|---|")
    for name, group in (("grasped", [x for x in closed if x["grasp"]]), ("missed", [x for x in closed if not x["grasp"]])):
        print(f"| {name} | {len(group)} | {median_range([x['above_grasp_cm'] for x in group])} | "
              f"{median_range([x['to_surface_cm'] for x in group])} | {median_range([x['rise_cm'] for x in group])} |")


if __name__ == "__main__":
    main()
