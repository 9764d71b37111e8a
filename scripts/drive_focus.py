#!/usr/bin/env python3
"""Where does a scene seen from further back sit in the frame? The twin's drive focus, and how well a zoom-out
about it (against one about the image centre) stands in for a start further back.

    .venv/bin/python scripts/drive_focus.py                                  # the focus: [data] zoom_focus
    .venv/bin/python scripts/drive_focus.py --task retrieve_clothing --distances 1.0 1.5 --seeds 0 1 2 \\
        --stills docs/results/drive_focus_retrieve_clothing.png
    .venv/bin/python scripts/drive_focus.py --self-mask data/rc-press-dist     # a collection made before the mask

The head camera is pitched down: backing the base off along its heading shrinks the scene about the horizon
straight ahead (PyBulletRobot.drive_focus, above the frame), not about the image centre (docs/model.md,
"Thirteenth session"). With --task, for each seed the task's scene is built with the robot at `--near` m
(the demonstrations' start) and at each of `--distances`; the task keypoints are projected from both, and
per distance the script prints the keypoints' mean image error of the zoom prediction about the focus and
about the centre (model-input pixels at --rows × 2·rows), with the scale s = D / (D + Δ) fitted from the
keypoints, D the object's distance along the drive from the near start (stage 2's `approach_depth`).
--stills renders the near and far left frames and the near frame zoomed about each point, side by side.
--self-mask DIR writes DIR/self_mask.npz (where the robot sees its own body in its start frames), which
`msarnn collect` writes since 2026-12-25, into a collection made before.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def fit_depth(near: np.ndarray, far: np.ndarray, focus: np.ndarray, delta: float) -> float:
    """near, far (..., 2) keypoints, focus (2,) → D of s = D / (D + delta), least squares on the scale."""
    d_near, d_far = (near - focus).reshape(-1), (far - focus).reshape(-1)
    s = float(np.dot(d_near, d_far) / np.dot(d_near, d_near))
    return s * delta / (1.0 - s)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", help="a task of sim.tasks (omit for the focus alone)")
    ap.add_argument("--near", type=float, default=0.5, help="m, the demonstrations' start distance (default 0.5)")
    ap.add_argument("--distances", type=float, nargs="+", default=[1.0, 1.5])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--rows", type=int, default=32, help="model-input rows the errors are quoted in (default 32)")
    ap.add_argument("--stills", help="PNG of the near, far and zoomed left frames (first seed, last distance)")
    ap.add_argument("--self-mask", metavar="DIR", help="write DIR/self_mask.npz for a collection made before it")
    args = ap.parse_args(argv)
    if args.self_mask:
        from dataio.dataset import DatasetError, list_episodes
        from studies.collect import write_start_self_mask

        try:
            list_episodes(args.self_mask)
        except DatasetError as e:
            ap.error(f"--self-mask: {e}; allowed: a collection's folder")
        print(f"wrote {write_start_self_mask(args.self_mask)}")
        return 0
    if args.near <= 0 or any(d <= args.near for d in args.distances):
        ap.error(f"--distances {args.distances} must all be greater than --near {args.near} (> 0)")

    from robot_hal.pybullet_robot import PyBulletRobot

    robot = PyBulletRobot(render=False)
    robot.reset()
    focus = robot.drive_focus()
    robot.close()
    print(f"drive focus (row, col), normalized: left {focus[0].round(4).tolist()}, right {focus[1].round(4).tolist()}")
    print(f"  [data] zoom_focus = [{focus[0, 0]:.3f}, {focus[0, 1]:.3f}]")
    if not args.task:
        return 0

    from sim.tasks import TASK_REGISTRY, TaskConfig
    from sim.world import World, WorldConfig

    if args.task not in TASK_REGISTRY:
        ap.error(f"--task {args.task!r}: allowed {sorted(TASK_REGISTRY)}")
    rows, cols = args.rows, 2 * args.rows
    px = np.array([rows - 1, cols - 1], dtype=np.float64)

    def view(seed: int, distance: float, render: bool):
        world = World(WorldConfig(args.task, seed, TaskConfig(start_distance=distance), render=render))
        try:
            obs = world.reset()
            kp = world.robot.project(world.task.keypoints())          # (2, K, 2)
            return kp, (obs.left if render else None)
        finally:
            world.close()

    centre = np.array([0.5, 0.5])
    for d in args.distances:
        delta = d - args.near
        errs_f, errs_c, depths = [], [], []
        pairs = [(view(s, args.near, False)[0], view(s, d, False)[0]) for s in args.seeds]
        depth = float(np.median([fit_depth(n, f, focus[0], delta) for n, f in pairs]))
        scale = depth / (depth + delta)
        for near, far in pairs:
            errs_f.append(np.linalg.norm((focus[:, None] + scale * (near - focus[:, None]) - far) * px, axis=-1).mean())
            sc = float(np.dot((near - centre).reshape(-1), (far - centre).reshape(-1))
                       / np.dot((near - centre).reshape(-1), (near - centre).reshape(-1)))   # the centre's best scale
            errs_c.append(np.linalg.norm((centre + sc * (near - centre) - far) * px, axis=-1).mean())
            depths.append(fit_depth(near, far, focus[0], delta))
        print(f"{args.task} from {args.near:.2f} to {d:.2f} m: D = {depth:.3f} m (seeds {np.round(depths, 3).tolist()}), "
              f"s = {scale:.3f}; keypoint error of the zoom about the focus {np.mean(errs_f):.2f} px, "
              f"about the centre (its best scale) {np.mean(errs_c):.2f} px ({rows}×{cols})")
    if args.stills:
        import torch
        from PIL import Image

        from msarnn.augment import zoom_out

        d = args.distances[-1]
        near_img = view(args.seeds[0], args.near, True)[1]
        far_img = view(args.seeds[0], d, True)[1]
        pairs = [(view(args.seeds[0], args.near, False)[0], view(args.seeds[0], d, False)[0])]
        depth = fit_depth(*pairs[0], focus[0], d - args.near)
        scale = depth / (depth + d - args.near)
        frames = torch.from_numpy(near_img).permute(2, 0, 1).float().div(255.0)[None, None]
        about_focus = zoom_out(frames, scale, None, tuple(focus[0]))[0][0, 0]
        about_centre = zoom_out(frames, scale)[0][0, 0]
        tiles = [near_img, far_img] + [(t.permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
                                       for t in (about_focus, about_centre)]
        Image.fromarray(np.concatenate(tiles, axis=1)).save(args.stills)
        print(f"wrote {args.stills}: left frames at {args.near} m, at {d} m, the first zoomed by {scale:.3f} about "
              f"the focus, and about the centre")
    return 0


if __name__ == "__main__":
    sys.exit(main())
