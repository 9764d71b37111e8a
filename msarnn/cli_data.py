"""`msarnn` commands on the twin's robot and its datasets: info, collect, dagger, view, check-data, export-dataset.

Each command is a pair: `add_<command>(subparsers)` (its options, with an example) and `_cmd_<command>(args)`;
msarnn.cli composes them. Imports are deferred to the command that needs them.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from dataio.errors import InputError
from msarnn.argtypes import check_new_file, count, number, sub_parser as _sub


def add_info(sub) -> None:
    p = _sub(sub, "info", "print the robot's actuated DoF (names, limits) read from the URDF", "msarnn info")
    p.add_argument("--urdf", default=None, help="robot URDF (default: the shipped mobile manipulator)")
    p.set_defaults(func=_cmd_info)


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


def add_collect(sub) -> None:
    from sim.tasks import TASK_NAMES

    p = _sub(sub, "collect", "collect scripted-expert demonstrations (one .npz per episode; resumable)",
             "msarnn collect --task place_coffee --episodes 54 --out data/place_coffee --workers 2 --seed 0")
    p.add_argument("--task", required=True, choices=TASK_NAMES)
    p.add_argument("--episodes", type=count(1, 100_000), default=54,
                   help="successful demonstrations to keep (default 54, as in the paper)")
    p.add_argument("--out", required=True, help="dataset folder (created; re-running resumes)")
    p.add_argument("--workers", type=count(1, 256), default=1, help="parallel worker processes (one twin each)")
    p.add_argument("--seed", type=count(0), default=0, help="collection seed; attempt a uses world seed f(seed, a)")
    p.add_argument("--start-distance", type=number(0.0, 2.0, " m"), default=0.5,
                   help="metres behind the working pose (default 0.5)")
    p.add_argument("--placements", default="taught",
                   help="object placements: taught = 3 lateral placements crossed with the 3 starts (default); "
                        "continuous = a seeded uniform draw over the taught range [-5, +5] cm per attempt; "
                        "wide = the start drawn over the taught starts' range [-15, +15] cm and the object offset over "
                        "[-10, +10] cm, independently, per attempt; "
                        "fixed = always the nominal place (the layout before 2026-12-15)")
    p.add_argument("--tempo", choices=["fixed", "varied", "cruise", "cruise-set-off"], default="fixed",
                   help="the approach's tempo: fixed (every expert drive alike, default), varied (a seeded drive "
                        "speed and pauses per demonstration, as a teleoperator's) or cruise (the base cruises at a "
                        "seeded speed, 0.08-0.16 m/s, so a longer drive takes longer; pauses as varied; the arm reaches as the base "
                        "arrives) or cruise-set-off (the same, the arm moving as the robot sets off): sim/tempo.py")
    p.add_argument("--start-jitter", type=number(0.0, 0.35, " m"), default=0.0,
                   help="start distance drawn uniformly in --start-distance ± this per demonstration (default 0; "
                        "0.15 keeps a 50 cm start; --start-distance 0.6 --start-jitter 0.25 gives drives whose length "
                        "only the images tell, 100/150 cm still unseen)")
    p.add_argument("--stop-jitter", type=number(0.0, 0.1, " m"), default=0.0,
                   help="with a cruise: where the base stops drawn in ± this along its way per demonstration "
                        "(default 0; the approach then makes up for it, as after a teleoperator's stop)")
    p.add_argument("--object-jitter", type=number(0.0, 0.10, " m"), default=None,
                   help="each task object's (x, y) drawn in ± this around its place (default: the task's nominal "
                        "0.03, as the scenario files' nominal condition); wider makes the object's depth something "
                        "only the images tell")
    p.add_argument("--cruise-speed", type=number(0.02, 0.4, " m/s"), nargs=2, metavar=("LO", "HI"), default=None,
                   help="with a cruise: the range each demonstration's cruise speed is drawn from (default 0.08 0.16 "
                        "m/s; faster cruises leave more of an evaluation's horizon to the grasp after a far start)")
    p.add_argument("--anchor-keypoints", action="store_true",
                   help="also record the task's anchor keypoints (twin-only: retrieve_clothing's basket wall facing the "
                        "robot, in view from far where the garment is hidden) after its keypoints, so the keypoint "
                        "term ties attention points to them too")
    p.add_argument("--horizon", type=count(1, 2000), default=150,
                   help="control steps per episode (default 150; longer drives need more: 250 covers 0.85 m starts)")
    p.set_defaults(func=_cmd_collect)


def _cmd_collect(args) -> int:
    from studies.collect import collect

    summary = collect(args.task, args.episodes, args.out, workers=args.workers, seed=args.seed,
                      start_distance=args.start_distance, placements=args.placements, tempo=args.tempo,
                      start_jitter=args.start_jitter, horizon=args.horizon, stop_jitter=args.stop_jitter,
                      object_jitter=args.object_jitter,
                      cruise_speed=None if args.cruise_speed is None else tuple(args.cruise_speed),
                      anchor_keypoints=args.anchor_keypoints)
    print(json.dumps(summary, indent=2))
    print(f"dataset: {summary['out']} ({summary['kept']} episodes; attempts in {Path(summary['out']) / 'attempts.jsonl'})")
    return 1 if "error" in summary else 0


def add_dagger(sub) -> None:
    from sim.tasks import TASK_NAMES

    p = _sub(sub, "dagger", "one DAgger round in the twin: the learner drives, the expert takes over and relabels "
             "(aggregate dataset = demonstrations + relabelled episodes; resumable)",
             "msarnn dagger --task take_kettle --policy runs/take_kettle-msa --demos data/take_kettle "
             "--episodes 54 --out data/take_kettle-dagger1")
    p.add_argument("--task", required=True, choices=TASK_NAMES)
    p.add_argument("--policy", required=True, help="the learner: a checkpoint (or run) folder")
    p.add_argument("--demos", required=True, help="the demonstrations (a dataset folder) the round aggregates with")
    p.add_argument("--episodes", type=count(1, 100_000), default=54, help="relabelled episodes to keep (default 54)")
    p.add_argument("--out", required=True, help="aggregate dataset folder (created; re-running resumes)")
    p.add_argument("--seed", type=count(0), default=1, help="round seed: layouts, takeover steps, world seeds (default 1)")
    p.add_argument("--takeover", type=count(1, 149), nargs=2, default=[10, 60], metavar=("MIN", "MAX"),
                   help="the expert takes over at a step drawn uniformly from [MIN, MAX] (default 10 60)")
    p.add_argument("--start-distance", type=number(0.0, 2.0, " m"), default=0.5,
                   help="metres behind the working pose (default 0.5)")
    p.set_defaults(func=_cmd_dagger)


def _cmd_dagger(args) -> int:
    from studies.dagger import dagger

    summary = dagger(args.task, args.policy, args.demos, args.episodes, args.out, seed=args.seed,
                     takeover=(args.takeover[0], args.takeover[1]), start_distance=args.start_distance)
    print(json.dumps(summary, indent=2))
    print(f"aggregate dataset: {summary['out']} ({summary['demonstrations']} demonstrations + "
          f"{summary['dagger_kept']} relabelled episodes); train on it with msarnn train --data {summary['out']}")
    return 1 if "error" in summary else 0


def add_view(sub) -> None:
    p = _sub(sub, "view", "render a dataset episode as a PNG strip or an MP4 (stereo side by side, stage flags)",
             "msarnn view data/place_coffee/episode_000000.npz --out ep0.mp4")
    p.add_argument("episode")
    p.add_argument("--out", default=None, help=".png (strip) or .mp4; default: beside the episode, .png")
    p.add_argument("--every", type=count(1), default=15, help="strip: one frame every N steps")
    p.add_argument("--rerun", default=None, metavar="OUT.rrd",
                   help="write a Rerun recording (alone, or beside --out): both eyes, keypoints, motor and "
                        "target curves, stages (the rerun extra; entity paths: docs/scenarios.md)")
    p.add_argument("--overwrite", action="store_true", help="replace --out when it exists")
    p.set_defaults(func=_cmd_view)


def _cmd_view(args) -> int:
    from dataio.dataset import load_episode
    from studies.video import episode_frames, write_mp4, write_strip

    if args.rerun is not None:  # --rerun alone writes only the recording; with --out, both
        _view_rerun(args)
        if args.out is None:
            return 0
    out = Path(args.out or Path(args.episode).with_suffix(".png"))
    if out.suffix not in (".png", ".mp4"):
        raise InputError(f"--out {out}: suffix {out.suffix or '(none)'!r} is not allowed; allowed: .png (strip) or .mp4 (video)")
    check_new_file(out, "--out", args.overwrite)
    ep = load_episode(args.episode)
    if out.suffix == ".mp4":
        write_mp4(episode_frames(ep), out, fps=float(ep.meta["control_rate_hz"]))
    else:
        write_strip(episode_frames(ep, every=args.every), out, every=1)
    flags = {n: bool(v) for n, v in zip(ep.meta["stage_names"], ep.stages[-1])}
    print(f"{args.episode}: task {ep.meta['task']}, seed {ep.meta['seed']}, {ep.length} steps, final stages {flags}")
    print(f"wrote {out}")
    return 0


def _view_rerun(args) -> None:
    from dataio.dataset import load_episode
    from studies.rerun_log import require_rerun, write_dataset_episode

    out = Path(args.rerun)
    if out.suffix != ".rrd":
        raise InputError(f"--rerun {out}: suffix {out.suffix or '(none)'!r} is not allowed; allowed: .rrd")
    check_new_file(out, "--rerun", args.overwrite)
    require_rerun()
    ep = load_episode(args.episode)
    write_dataset_episode(ep, out)
    print(f"{args.episode}: task {ep.meta['task']}, seed {ep.meta['seed']}, {ep.length} steps")
    print(f"wrote {out} (open it with: rerun {out})")


def add_check_data(sub) -> None:
    p = _sub(sub, "check-data", "validate every episode file of a dataset folder, then check that its demonstrations "
             "take one way (studies.demo_check)", "msarnn check-data data/place_coffee")
    p.add_argument("data", help="folder of episode_*.npz files, or a LeRobot v3.0 dataset")
    p.add_argument("--gap", type=float, default=None, metavar="RAD",
                   help="arm configurations farther apart than this in some joint are different ways (default 1.0)")
    p.add_argument("--json", metavar="FILE", help="also write the report as JSON (atomic)")
    p.add_argument("--strict", action="store_true", help="exit 1 when the demonstrations take more than one way")
    p.set_defaults(func=_cmd_check_data)


def _cmd_check_data(args) -> int:
    from dataio.lerobot_format import is_lerobot_dataset
    from studies.collect import check_dataset
    from studies.demo_check import GAP, check_ways, load_demos

    data = Path(args.data)
    if not data.is_dir():
        raise InputError(f"check-data {data}: not a folder; allowed: a folder of episode_*.npz files or a LeRobot "
                         f"v3.0 dataset")
    gap = GAP if args.gap is None else args.gap
    if not (math.isfinite(gap) and gap > 0):
        raise InputError(f"--gap {args.gap!r}: allowed a number > 0 (rad)")
    lerobot = is_lerobot_dataset(data)
    problems = [] if lerobot else check_dataset(data)
    for p in problems:
        print(p)
    n = len(list(data.glob("episode_*.npz")))
    if not lerobot:
        print(f"{data}: {n} episode files, {len(problems)} bad")
    if problems:
        return 1
    demos = load_demos(data)
    if len(demos) < 2:
        print(f"{data}: {len(demos)} episode(s); the one-way check needs at least 2")
        return 0 if demos else 1
    report = check_ways(demos, gap=gap)
    if report.ways > 1 or report.outliers:
        print(f"ways at step ~{report.phase_step} ({report.dims}): "
              + ", ".join(f"way {w}: {sum(1 for v in report.labels.values() if v == w)} episodes"
                          for w in range(report.ways))
              + (f", outliers: {', '.join(k for k, v in report.labels.items() if v < 0)}" if report.outliers else ""))
    for a, b, sd, td in report.unpredictable[:10]:
        print(f"  {a}: its nearest scene is {b} (scene distance {sd:.3f}), their arms {td:.2f} rad apart")
    if len(report.unpredictable) > 10:
        print(f"  ... and {len(report.unpredictable) - 10} more (--json lists all)")
    print(report.verdict)
    if args.json:
        from dataio.atomic import atomic_write_text

        atomic_write_text(args.json, json.dumps(report.to_dict(), indent=2))
    return 1 if args.strict and not report.ok else 0


def add_export_dataset(sub) -> None:
    from dataio.lerobot_format import CODECS, FORMATS

    p = _sub(sub, "export-dataset", "write a dataset folder as a LeRobot v3.0 dataset (parquet + mp4; docs/datasets.md)",
             "msarnn export-dataset --data data/take_kettle --format lerobot --out exports/take_kettle")
    p.add_argument("--data", required=True, metavar="DIR", help="folder of episode_*.npz files (one task)")
    p.add_argument("--format", required=True, choices=FORMATS)
    p.add_argument("--out", required=True, metavar="OUT", help="dataset folder to create (must not exist or be empty)")
    p.add_argument("--codec", default="h264", choices=sorted(CODECS),
                   help="h264: lossless YUV 4:4:4 (default); av1: LeRobot's defaults (yuv420p, crf 30), smaller, lossy")
    p.add_argument("--crf", type=int, default=None, help="override the codec's constant rate factor")
    p.set_defaults(func=_cmd_export_dataset)


def _cmd_export_dataset(args) -> int:
    from dataio.lerobot_format import export_lerobot
    from robot_hal.urdf_spec import MOTOR_NAMES

    summary = export_lerobot(args.data, args.out, MOTOR_NAMES, codec=args.codec, crf=args.crf)
    print(json.dumps(summary, indent=2))
    return 0


COMMANDS = (add_info, add_collect, add_dagger, add_view, add_check_data, add_export_dataset)
