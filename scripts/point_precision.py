#!/usr/bin/env python3
"""How precisely do a checkpoint's attention points tell where the object is, per image axis?

    .venv/bin/python scripts/point_precision.py --policy checkpoints/open_microwave/msa --data data/om-square

Across the demonstrations of a twin dataset (which record the task keypoints' image positions,
`keypoints_px`), at each of a few control steps: how far the keypoint's image position spreads over
the episodes (std, in model-input pixels, rows and columns apart) and how much of that spread the
attention point tied to it (point k for keypoint k, as the keypoint term ties them) does not
explain (the residual std of a least-squares line from the point's coordinate to the keypoint's).
Rows are mostly the object's distance from the robot, columns its lateral place: a policy cannot
act on a spread its points do not resolve (docs/model.md, "The object's depth"). Twin-only: a real
robot's demonstrations have no keypoints.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def unexplained(points: np.ndarray, keypoints: np.ndarray) -> tuple[float, float]:
    """points, keypoints (E,) one coordinate over E episodes → (keypoint spread std, residual std of the
    keypoint after the best line from the point). A point that does not move explains nothing (residual =
    spread); one that moves with the keypoint explains it all (residual 0)."""
    points, keypoints = np.asarray(points, np.float64), np.asarray(keypoints, np.float64)
    if points.shape != keypoints.shape or points.ndim != 1 or len(points) < 3:
        raise ValueError(f"need two equal (E,) arrays with E >= 3, got {points.shape} and {keypoints.shape}")
    spread = float(keypoints.std())
    if points.std() < 1e-12:
        return spread, spread
    a = np.c_[points, np.ones_like(points)]
    coef = np.linalg.lstsq(a, keypoints, rcond=None)[0]
    return spread, float((keypoints - a @ coef).std())


def precision_table(points: np.ndarray, keypoints: np.ndarray, steps: list[int], size: tuple[int, int]) -> list[dict]:
    """points (E, T, 2, N, 2) and keypoints (E, T, 2, K, 2), both (row, col) normalized to [0, 1]; size
    (H, W) the model input → one row per (eye, keypoint, step, axis), in pixels of the model input."""
    rows = []
    for eye in range(points.shape[2]):
        for k in range(min(keypoints.shape[3], points.shape[3])):
            for t in steps:
                if t >= points.shape[1]:
                    raise ValueError(f"step {t} is past the episodes' {points.shape[1]} steps")
                for axis, name in ((0, "row"), (1, "col")):
                    spread, res = unexplained(points[:, t, eye, k, axis], keypoints[:, t, eye, k, axis])
                    rows.append({"eye": "left right".split()[eye], "keypoint": k, "step": t, "axis": name,
                                 "spread_px": spread * size[axis], "unexplained_px": res * size[axis],
                                 "explained": float(1.0 - (res / spread) ** 2) if spread > 1e-9 else float("nan")})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", required=True, help="an MSARNN checkpoint or run folder")
    ap.add_argument("--data", required=True, type=Path, help="a twin dataset with keypoints_px")
    ap.add_argument("--steps", type=int, nargs="+", default=[0, 15, 30])
    ap.add_argument("--episodes", type=int, default=54, help="at most this many demonstrations (default 54)")
    ap.add_argument("--json", type=Path, default=None, help="also write the rows here")
    args = ap.parse_args()
    if args.episodes < 3:
        sys.exit(f"point_precision: --episodes must be at least 3 (the read-out is fitted over episodes), got {args.episodes}")

    import torch

    from dataio.dataset import DatasetError, load_episode
    from msarnn.diagnostic_io import open_policy_on_data, print_rows

    opened = open_policy_on_data("point_precision", args.policy, args.data,
                                 why="the points are tied to that task's keypoints")
    paths, policy = opened.paths[:args.episodes], opened.policy
    if len(paths) < 3:
        sys.exit(f"point_precision: {args.data}: {len(paths)} episodes; at least 3 are needed")
    if any(t < 0 for t in args.steps):
        sys.exit(f"point_precision: --steps must be ≥ 0, got {args.steps}")
    h, w = policy.config.image_height, policy.config.image_width
    pts, kps = [], []
    for path in paths:
        try:
            ep = load_episode(path)
        except DatasetError as e:
            sys.exit(f"point_precision: {e}")
        if ep.keypoints_px is None:
            sys.exit(f"point_precision: {path}: no keypoints_px (a twin dataset records them; a real robot's does not)")
        pl, pr = policy.episode_points(ep.left, ep.right)
        pts.append(torch.stack([pl, pr], 1).numpy())
        kps.append(np.asarray(ep.keypoints_px, np.float64))
    n = min(len(p) for p in pts)
    try:
        rows = precision_table(np.stack([p[:n] for p in pts]), np.stack([k[:n] for k in kps]), args.steps, (h, w))
    except ValueError as e:
        sys.exit(f"point_precision: --steps: {e}")
    print_rows(f"{args.policy} on {len(paths)} demonstrations of {args.data} ({h}x{w} input):",
               [("eye", "eye", "{}"), ("keypoint", "keypoint", "{}"), ("step", "step", "{}"), ("axis", "axis", "{}"),
                ("keypoint spread (px)", "spread_px", "{:.2f}"),
                ("not explained by its point (px)", "unexplained_px", "{:.2f}"), ("explained", "explained", "{:.2f}")],
               rows, args.json)

if __name__ == "__main__":
    main()
