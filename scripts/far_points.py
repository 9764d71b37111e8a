#!/usr/bin/env python3
"""Does a checkpoint's encoder find the object from far away? Its attention points on real far start frames
against the same scene's near frame zoomed out as training zooms it — in seconds, before any closed loop.

    .venv/bin/python scripts/far_points.py --task retrieve_clothing \\
        --policy runs/rc-appr/checkpoints/step_00001000 runs/rc-appr-seed1/checkpoints/step_00001000

For each seed the task's scene is built with the robot at --near m (the demonstrations' start) and at each of
--distances; per checkpoint and distance the script prints, over the seeds (median, max), the distance from
the task's first keypoint to the nearest attention point of the left eye in the 256×128 camera image
(`studies.look.PIXELS`, as `scripts/distance_attention.py` measures it in closed loop): on the real far frame,
and on the near frame shrunk about the checkpoint's `[data] zoom_focus` by the scale the keypoints say
(s = D / (D + Δ), fitted per seed about the drive focus; the stand-in the far-start recipes train on). A
checkpoint that finds the object on the zoomed frames and not on the real ones has learnt the zoom, not the
distance: what a real far frame shows beyond the near one (more floor, the table's front, the room) is edge
replication in the zoom. The seeds are scene seeds of `sim.world.World` (default 100–107), not those of any
scenario file.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def nearest_px(points: np.ndarray, keypoint: np.ndarray, pixels: np.ndarray) -> float:
    """points (N, 2), keypoint (2,), both normalized (row, col) → the nearest point's distance [px]."""
    return float(np.linalg.norm((points - keypoint[None]) * pixels, axis=-1).min())


def fit_scale(near: np.ndarray, far: np.ndarray, focus: np.ndarray) -> float:
    """near, far (K, 2) keypoints, focus (2,) → the s of far − f = s·(near − f), least squares."""
    a, b = (near - focus).reshape(-1), (far - focus).reshape(-1)
    return float(np.dot(a, b) / np.dot(a, a))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", required=True)
    ap.add_argument("--policy", nargs="+", required=True, help="checkpoint folders (or run folders: their newest)")
    ap.add_argument("--near", type=float, default=0.5)
    ap.add_argument("--distances", type=float, nargs="+", default=[1.0, 1.5])
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(100, 108)))
    ap.add_argument("--keypoint", type=int, default=0,
                    help="which keypoint to measure against: an index into the task's keypoints followed by its "
                         "anchor keypoints (Task.anchor_keypoints; default 0, the first keypoint)")
    args = ap.parse_args(argv)
    if args.near <= 0 or any(d <= args.near for d in args.distances):
        ap.error(f"--distances {args.distances} must all be greater than --near {args.near} (> 0)")

    from msarnn.checkpoint import CheckpointError
    from msarnn.policy import MSARNNPolicy
    from sim.tasks import TASK_REGISTRY, TaskConfig
    from sim.world import World, WorldConfig

    if args.task not in TASK_REGISTRY:
        ap.error(f"--task {args.task!r}: allowed {sorted(TASK_REGISTRY)}")
    policies = {}
    for p in args.policy:
        try:
            policies[p] = MSARNNPolicy.from_checkpoint(p, warmup=False)
        except (CheckpointError, FileNotFoundError) as e:
            ap.error(f"--policy {p}: {e}")

    def view(seed: int, distance: float):
        world = World(WorldConfig(args.task, seed, TaskConfig(start_distance=distance), render=True))
        try:
            obs = world.reset()
            own, anchors = world.task.keypoints(), world.task.anchor_keypoints()
            points = np.concatenate([own, anchors])
            if not 0 <= args.keypoint < len(points):
                ap.error(f"--keypoint {args.keypoint}: allowed 0 .. {len(points) - 1} ({args.task} has "
                         f"{len(own)} keypoints and {len(anchors)} anchors)")
            kp = world.robot.project(points)[:, args.keypoint:args.keypoint + 1]
            return obs.left, obs.right, kp, world.robot.drive_focus(), world.robot.self_mask()
        finally:
            world.close()

    views = {(s, d): view(s, d) for s in args.seeds for d in [args.near, *args.distances]}
    print(f"{args.task}: nearest left attention point to keypoint {args.keypoint} [px of 256×128], median (max) over "
          f"seeds {args.seeds}")
    print("| checkpoint | zoom_focus | " + " | ".join(f"{d:.2f} m real | zoomed | body kept" for d in
                                                  args.distances) + " |")
    print("|---|---|" + "---|---|---|" * len(args.distances))
    for name, pol in policies.items():
        focus = _zoom_focus(pol)
        figs = probe(pol, views, args.seeds, args.near, args.distances, focus)   # views' keypoints: the one asked for
        cells = [" | ".join(f"{np.median(v):.1f} ({np.max(v):.1f})" for v in figs[d].values()) for d in args.distances]
        print(f"| {name} | {[round(v, 3) for v in focus] if focus else 'centre'} | " + " | ".join(cells) + " |")
    return 0


def probe(policy, views: dict, seeds: list[int], near: float, distances: list[float],
          focus: tuple[float, ...]) -> dict[float, dict[str, list[float]]]:
    """views[(seed, distance)] = (left, right (H0, W0, 3) uint8, keypoints (2, K, 2), drive focus (2, 2), body (2, H0, W0)
    bool) → per distance {"real", "zoomed", "kept"}: per seed the nearest left point's distance to the first keypoint
    [px], on the real far frame, on the near frame zoomed about `focus` (() the centre) by the keypoints' scale, and
    the same with the robot's body left in place (msarnn.approach.approach_frames)."""
    import torch
    import torch.nn.functional as F

    from msarnn.approach import approach_frames
    from msarnn.augment import zoom_out
    from studies.look import PIXELS

    out = {}
    for d in distances:
        figs = {"real": [], "zoomed": [], "kept": []}
        for s in seeds:
            left, right, kp, _, _ = views[(s, d)]
            pl, _ = policy.episode_points(left[None], right[None])
            figs["real"].append(nearest_px(pl[0].numpy(), kp[0, 0], PIXELS))
            nl, nr, nkp, drive, body = views[(s, near)]
            scale = fit_scale(nkp[0], kp[0], drive[0] if focus else np.array([0.5, 0.5]))
            frames = torch.stack([policy.images(nl)[0], policy.images(nr)[0]])               # (2, 3, H, W)
            mask = F.interpolate(torch.from_numpy(body).float()[:, None], size=frames.shape[-2:], mode="area")
            zoomed, zkp = zoom_out(frames[None], scale, nkp[None].astype(np.float32), focus)
            kept = approach_frames(frames, 1, 1.0, scale / (1.0 - scale), focus, mask)      # one step, 1 m back at depth Z
            for key, f in (("zoomed", zoomed[0]), ("kept", kept[0])):
                with torch.inference_mode():
                    zl, _ = policy.model.extract_points(f[None, 0], f[None, 1])
                figs[key].append(nearest_px(zl[0].float().numpy(), zkp[0, 0, 0], PIXELS))
        out[d] = figs
    return out


def _zoom_focus(policy) -> tuple[float, ...]:
    """The checkpoint's training [data] zoom_focus (() = about the centre, also for checkpoints from before it)."""
    from msarnn.checkpoint import read_meta

    meta = read_meta(policy.checkpoint_path)[0]                       # the metadata alone, not the weights again
    return tuple(float(v) for v in ((meta.get("train_config") or {}).get("data") or {}).get("zoom_focus", ()) or ())


if __name__ == "__main__":
    sys.exit(main())
