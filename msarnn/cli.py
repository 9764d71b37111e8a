"""The `msarnn` command: one entry point for the twin, the dataset, training, evaluation and sweeps.

    msarnn info                                   # the robot's 13 actuated DoF and their limits
    msarnn demo                                   # the main job: a short sweep on the headless twin
    msarnn collect --task place_coffee --episodes 54 --out data/place_coffee --workers 2
    msarnn view data/place_coffee/episode_000000.npz --out strip.png
    msarnn train --data data/place_coffee --out runs/place_coffee --recipe cpu
    msarnn eval --policy expert --scenario scenarios/place_coffee/nominal.toml --episodes 5
    msarnn sweep scenarios/sweeps/table3.toml --out runs/table3 --workers 2
    msarnn report runs/table3

Each subcommand's --help shows an example. This module is the only place that wires robot_hal, sim
and msarnn together; every import is deferred to the subcommand that needs it.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _sub(subparsers, name: str, help: str, example: str) -> argparse.ArgumentParser:
    return subparsers.add_parser(
        name, help=help, description=help, epilog=f"example:\n  {example}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


# ----------------------------------------------------------------------------------------------- info
def _cmd_info(args) -> int:
    from robot_hal.urdf_spec import DEFAULT_URDF, load_robot_spec

    spec = load_robot_spec(args.urdf or DEFAULT_URDF)
    print(f"robot: {args.urdf or DEFAULT_URDF}")
    print(f"actuated DoF: {len(spec.joints)}  (9 arm + 4 base)   stereo {spec.camera_width}x{spec.camera_height}, "
          f"baseline {spec.stereo_baseline:.3f} m")
    print(f"{'#':>2} {'joint':<12} {'lower':>8} {'upper':>8} {'vel':>7} {'acc':>7} {'jerk':>7} {'effort':>7}")
    for i, j in enumerate(spec.joints):
        print(f"{i:>2} {j.name:<12} {j.lower:>8.3f} {j.upper:>8.3f} {j.max_velocity:>7.2f} {j.max_acceleration:>7.2f} "
              f"{j.max_jerk:>7.1f} {j.max_effort:>7.1f}")
    return 0


# -------------------------------------------------------------------------------------------- collect
def _cmd_collect(args) -> int:
    from sim.collect import collect

    summary = collect(args.task, args.episodes, args.out, workers=args.workers, seed=args.seed,
                      start_distance=args.start_distance)
    print(json.dumps(summary, indent=2))
    return 1 if "error" in summary else 0


def _cmd_view(args) -> int:
    from sim.dataset import load_episode
    from sim.video import episode_frames, write_mp4, write_strip

    ep = load_episode(args.episode)
    out = Path(args.out or Path(args.episode).with_suffix(".png"))
    if out.suffix == ".mp4":
        write_mp4(episode_frames(ep), out)
    elif out.suffix == ".png":
        write_strip(episode_frames(ep, every=args.every), out, every=1)
    else:
        print(f"--out {out}: allowed suffixes .png (strip) or .mp4 (video)", file=sys.stderr)
        return 2
    flags = {n: bool(v) for n, v in zip(ep.meta["stage_names"], ep.stages[-1])}
    print(f"{args.episode}: task {ep.meta['task']}, seed {ep.meta['seed']}, {ep.length} steps, final stages {flags}")
    print(f"wrote {out}")
    return 0


def _cmd_check_data(args) -> int:
    from sim.collect import check_dataset

    problems = check_dataset(args.data)
    for p in problems:
        print(p)
    n = len(list(Path(args.data).glob("episode_*.npz")))
    print(f"{args.data}: {n} episode files, {len(problems)} bad")
    return 1 if problems else 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="msarnn", description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n")[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = _sub(sub, "info", "print the robot's actuated DoF (names, limits) read from the URDF", "msarnn info")
    p.add_argument("--urdf", default=None, help="robot URDF (default: the shipped mobile manipulator)")
    p.set_defaults(func=_cmd_info)

    from sim.tasks import TASK_NAMES

    p = _sub(sub, "collect", "collect scripted-expert demonstrations (one .npz per episode; resumable)",
             "msarnn collect --task place_coffee --episodes 54 --out data/place_coffee --workers 2 --seed 0")
    p.add_argument("--task", required=True, choices=TASK_NAMES)
    p.add_argument("--episodes", type=int, default=54, help="successful demonstrations to keep (default 54, as in the paper)")
    p.add_argument("--out", required=True, help="dataset folder (created; re-running resumes)")
    p.add_argument("--workers", type=int, default=1, help="parallel worker processes (one twin each)")
    p.add_argument("--seed", type=int, default=0, help="collection seed; attempt a uses world seed f(seed, a)")
    p.add_argument("--start-distance", type=float, default=0.5, help="metres behind the working pose (default 0.5)")
    p.set_defaults(func=_cmd_collect)

    p = _sub(sub, "view", "render a dataset episode as a PNG strip or an MP4 (stereo side by side, stage flags)",
             "msarnn view data/place_coffee/episode_000000.npz --out ep0.mp4")
    p.add_argument("episode")
    p.add_argument("--out", default=None, help=".png (strip) or .mp4; default: beside the episode, .png")
    p.add_argument("--every", type=int, default=15, help="strip: one frame every N steps")
    p.set_defaults(func=_cmd_view)

    p = _sub(sub, "check-data", "validate every episode file of a dataset folder", "msarnn check-data data/place_coffee")
    p.add_argument("data")
    p.set_defaults(func=_cmd_check_data)

    try:
        from msarnn.train import add_cli as add_train_cli
    except ImportError as e:  # the training module is optional until it exists
        if "msarnn.train" not in str(e):
            raise
    else:
        add_train_cli(sub)

    try:
        from sim.cli_rollout import add_cli as add_rollout_cli
    except ImportError as e:
        if "sim.cli_rollout" not in str(e):
            raise
    else:
        add_rollout_cli(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted; re-run the same command to resume", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
