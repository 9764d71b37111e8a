#!/usr/bin/env python3
"""Per evaluation folder (`msarnn eval ... --traces`): success, how far the base drove, and where the
attention points sit relative to the object as it grows in the image (issue 21; paper Fig. 9a).

    .venv/bin/msarnn eval --policy CKPT --scenario scenarios/take_kettle/validation_distance_150.toml --traces --out runs/eval/X
    .venv/bin/python scripts/distance_attention.py runs/eval/X runs/eval/Y

Per folder, over its episodes (medians): k/n final-stage successes; the base's movement distance
[m] (the record's movement_distance_m) and its forward displacement at the end (odometry x of the
trace); the step the base last moved; the pixel distance (256×128 camera image, left eye) from the
task's first keypoint to the nearest attention point, averaged over the first 20 steps (object far
away) and over the 10 steps before the base stops (object near); and the keypoint's image row (0 top, 1
bottom, left eye) at the step the base brakes (`brake_step`: the last step at over half its cruise speed), with
its 10th–90th percentiles. `--data DIR` adds a row for a dataset folder's demonstrations (the same braking row;
their keypoints are recorded with the episodes), the row a policy that stops on what it sees should brake at.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from studies.look import PIXELS
from studies.report import load_episodes


def brake_step(x: np.ndarray) -> int | None:
    """(T,) forward base positions → the step after the last one that moves at over half the cruise speed (the
    median of the steps above half the fastest), or None when the base never drives (< 2 mm a step)."""
    v = np.diff(np.asarray(x, dtype=np.float64))
    if len(v) == 0 or v.max() <= 2e-3:
        return None
    cruise = np.median(v[v > 0.5 * v.max()])
    return int(np.where(v > 0.5 * cruise)[0].max()) + 1


def demo_row(data_dir: Path) -> str:
    from dataio.dataset import list_episodes, load_episode

    rows = []
    for f in list_episodes(data_dir):
        ep = load_episode(f)
        t = brake_step(ep.motor[:, 9])
        if t is not None and ep.keypoints_px is not None:
            rows.append(float(ep.keypoints_px[t, 0, 0, 0]))
    pct = np.percentile(rows, [10, 50, 90]) if rows else [np.nan] * 3
    return (f"| {data_dir.name} (demonstrations) | – | {len(rows)} demos | – | – | – | – | – | "
            f"{pct[1]:.2f} ({pct[0]:.2f}–{pct[2]:.2f}) |")


def episode_figures(trace: dict) -> dict | None:
    motor = trace["motor"]
    x = motor[:, 9] - motor[0, 9]
    moving = np.where(np.abs(np.diff(motor[:, 9:11], axis=0)).max(1) > 1e-3)[0]
    stop = int(moving.max()) + 1 if len(moving) else 0
    out = {"forward_m": float(x[-1]), "stop_step": stop}
    brake = brake_step(motor[:, 9])
    if brake is not None and "keypoints_px" in trace:
        out["brake_row"] = float(trace["keypoints_px"][brake, 0, 0, 0])
    if "keypoints_px" in trace and "points_left" in trace:
        kp = trace["keypoints_px"][:, 0, 0, :]                     # (T, 2) left eye, first keypoint
        pts = trace["points_left"]                                 # (T, N, 2)
        err = np.linalg.norm((pts - kp[:, None, :]) * PIXELS, axis=-1).min(1)   # (T,) nearest point [px]
        ok = np.isfinite(err)
        far = err[:20][ok[:20]]
        near = err[max(0, stop - 10):stop][ok[max(0, stop - 10):stop]] if stop else np.array([])
        out |= {"far_px": float(far.mean()) if len(far) else np.nan, "near_px": float(near.mean()) if len(near) else np.nan}
    return out


def folder_row(folder: Path) -> str:
    recs = load_episodes(folder)
    figs = []
    for r in recs:
        if r.get("trace") and Path(r["trace"]).is_file():
            with np.load(r["trace"]) as z:
                figs.append(episode_figures({k: z[k] for k in z.files}))
    k, n = sum(bool(r["success"]) for r in recs), len(recs)
    med = lambda key: np.nanmedian([f[key] for f in figs if key in f]) if figs else np.nan  # noqa: E731
    move = np.median([r["movement_distance_m"] for r in recs]) if recs else np.nan
    dist = recs[0]["start_distance"] if recs else np.nan
    rows = [f["brake_row"] for f in figs if "brake_row" in f]
    pct = np.percentile(rows, [10, 90]) if rows else [np.nan, np.nan]
    return (f"| {folder.name} | {dist:.2f} | {k}/{n} | {move:.2f} | {med('forward_m'):.2f} | {med('stop_step'):.0f} | "
            f"{med('far_px'):.1f} | {med('near_px'):.1f} | {med('brake_row'):.2f} ({pct[0]:.2f}–{pct[1]:.2f}) |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folders", type=Path, nargs="*")
    ap.add_argument("--data", type=Path, action="append", default=[],
                    help="a dataset folder (repeatable): its demonstrations' braking row")
    args = ap.parse_args()
    if not args.folders and not args.data:
        ap.error("give evaluation folders and/or --data dataset folders")
    print("| run | start m | success | movement m | forward m | base stops at step | nearest point, far (px) | "
          "nearest point, near (px) | keypoint row at braking (10–90 %) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for d in args.data:
        print(demo_row(d))
    for f in args.folders:
        print(folder_row(f))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
