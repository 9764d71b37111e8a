#!/usr/bin/env python3
"""Where does the base go from each taught start: demonstrations against a policy's episodes.

    .venv/bin/python scripts/base_spread.py --task open_microwave --run runs/table3 --condition visual_distractor

For each taught start offset, the base pose (x, y) at control step `--step` (default 60, after the
approach): mean ± std over the demonstrations in data/TASK and over the policy's taught-start
episodes in RUN (from their traces: run the sweep with `--traces`). The scene's objects are jittered
per episode, so where the expert's base ends varies from episode to episode when the task needs the
base to follow the object; a policy whose spread is much smaller drives to the average place and
does not follow the object. A mean offset between the two is a bias (e.g. a drift).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TAUGHT = (-0.15, 0.0, 0.15)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", required=True)
    ap.add_argument("--run", required=True, type=Path)
    ap.add_argument("--condition", default="nominal")
    ap.add_argument("--policy", default=None, help="policy name in the run (default: all)")
    ap.add_argument("--step", type=int, default=60)
    ap.add_argument("--data", type=Path, default=None, help="demonstrations (default data/TASK)")
    args = ap.parse_args()

    from dataio.dataset import list_episodes, load_episode

    t = args.step
    demos = []
    for path in list_episodes(args.data or ROOT / "data" / args.task):
        ep = load_episode(path)
        demos.append((ep.meta["task_settings"]["lateral_offset"], ep.motor[min(t, ep.length - 1)]))
    pol = []
    for line in (args.run / "episodes.jsonl").read_text().splitlines():
        r = json.loads(line)
        if (r["task"], r["condition"]) != (args.task, args.condition) or r.get("start_kind") != "taught" or not r.get("trace"):
            continue
        if args.policy and r["policy"] != args.policy:
            continue
        with np.load(r["trace"]) as z:
            pol.append((r["lateral_offset"], z["motor"][min(t, len(z["motor"]) - 1)], bool(r["success"])))
    if not pol:
        raise SystemExit(f"{args.run}: no traced taught-start episodes of {args.task}/{args.condition}")

    def cm(a: np.ndarray, i: int) -> str:
        return f"{100 * a[:, i].mean():+.1f} ± {100 * a[:, i].std():.1f}"

    print(f"{args.task} / {args.condition}: base pose at step {t} (cm, mean ± std)")
    print("| start | demos base y | policy base y | demos base x | policy base x | n demos / policy | policy success |")
    print("|---|---|---|---|---|---|---|")
    for off in TAUGHT:
        d = np.array([m for o, m in demos if abs(o - off) < 0.05])
        p = [(m, ok) for o, m, ok in pol if abs(o - off) < 0.05]
        if len(d) == 0 or not p:
            continue
        pm = np.array([m for m, _ in p])
        print(f"| {100 * off:+.0f} cm | {cm(d, 10)} | {cm(pm, 10)} | {cm(d, 9)} | {cm(pm, 9)} | {len(d)} / {len(pm)} | "
              f"{sum(ok for _, ok in p)}/{len(p)} |")


if __name__ == "__main__":
    main()
