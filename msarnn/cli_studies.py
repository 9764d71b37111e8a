"""`msarnn` commands that run studies: eval, serve-twin, make-keys, sweep, report, pca, look, export, demo.

Each command is a pair: `add_<command>(subparsers)` (its options, with an example) and `_cmd_<command>(args)`;
msarnn.cli composes them. Imports are deferred to the command that needs them.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from dataio.errors import InputError
from msarnn.argtypes import check_new_file, count, names, sub_parser as _sub


def add_eval(sub) -> None:
    p = _sub(sub, "eval", "run closed-loop episodes of a policy on a scenario; records episodes.jsonl, summary, table",
             "msarnn eval --policy checkpoints/place_coffee/msa --scenario scenarios/place_coffee/nominal.toml --episodes 10 --video")
    p.add_argument("--policy", required=True, help='"expert" or a checkpoint (folder or .json)')
    p.add_argument("--scenario", required=True, help="scenario TOML (docs/scenarios.md)")
    p.add_argument("--episodes", type=count(1, 100_000), default=None, help="override the scenario's episode count")
    p.add_argument("--out", default=None, help="run folder (default runs/eval/<task>-<condition>-<policy>)")
    p.add_argument("--video", action="store_true", help="write an MP4 per episode with attention points and stage flags")
    p.add_argument("--rerun", action="store_true",
                   help="write a Rerun recording per episode to OUT/rerun/*.rrd (the rerun extra; docs/scenarios.md)")
    p.add_argument("--workers", type=count(1, 256), default=1, help="worker processes (default 1)")
    p.add_argument("--resume", action="store_true",
                   help="continue a killed run in --out (refused when its records' fingerprints differ from this run's)")
    p.add_argument("--overwrite", action="store_true", help="replace the results of an earlier run in --out (other files kept)")
    p.add_argument("--traces", action="store_true", help="also write per-step traces to OUT/traces/*.npz (for `msarnn pca`)")
    p.add_argument("--robot", default=None, metavar="CONFIG",
                   help="run through RealRobotDriver with this robot config (e.g. configs/real_robot.twin.toml, "
                        "against `msarnn serve-twin`) instead of the in-process twin")
    p.set_defaults(func=_cmd_eval)


def _cmd_eval(args) -> int:
    from studies.policies import policy_name
    from studies.scenario import PolicyRef, Sweep, load_scenario
    from studies.sweep import run_sweep

    if args.robot is not None:
        return _cmd_eval_robot(args)
    scn = load_scenario(args.scenario)
    if args.episodes is not None:
        scn = scn.with_episodes(args.episodes)
    name = policy_name(args.policy)
    out = Path(args.out or f"runs/eval/{scn.task}-{scn.name}-{name}")
    sweep = Sweep(path=scn.path, name=f"eval {scn.task}/{scn.name}", description="", scenarios=(scn,),
                  policies=(PolicyRef(name=name, path=args.policy),))
    _prepare_out(out, args, "eval")
    rows = run_sweep(sweep, out, workers=args.workers, resume=args.resume,
                     videos=scn.episodes if args.video else 0, traces=args.traces,
                     reruns=scn.episodes if args.rerun else 0)
    _print_rows(rows, out)
    print(f"episodes: {out / 'episodes.jsonl'}  summary: {out / 'summary.json'}")
    return 0


def add_serve_twin(sub) -> None:
    p = _sub(sub, "serve-twin", "serve a scenario's episodes (one per reset) as a robot over ZeroMQ, for `eval --robot`",
             "msarnn serve-twin --scenario scenarios/take_kettle/nominal.toml --bind tcp://127.0.0.1:5555")
    p.add_argument("--scenario", required=True, help="scenario TOML whose episodes the twin serves")
    p.add_argument("--bind", default="tcp://127.0.0.1:5555", help="address (default loopback; others need --keys)")
    p.add_argument("--keys", default=None, metavar="DIR", help="CURVE key folder (server.key_secret, authorized/)")
    p.add_argument("--no-render", action="store_true", help="send blank images (physics only; for scripted experts)")
    p.add_argument("--episodes", type=int, default=None, help="override the scenario's episode count")
    p.add_argument("--duration", type=float, default=None, help="stop after this many seconds (default: until Ctrl-C)")
    p.set_defaults(func=_cmd_serve_twin)


def _cmd_serve_twin(args) -> int:
    import signal

    from robot_hal.zmq_server import RobotServer
    from studies.scenario import load_scenario
    from studies.twin_server import TwinEpisodes

    scn = load_scenario(args.scenario)
    if args.episodes is not None:
        scn = scn.with_episodes(args.episodes)
    server = RobotServer(TwinEpisodes(scn, render=not args.no_render), bind=args.bind, keys=args.keys,
                         log=lambda line: print(f"serve-twin: {line}", flush=True))
    signal.signal(signal.SIGUSR1, lambda *_: server.engage_estop("e-stop engaged (SIGUSR1)"))
    signal.signal(signal.SIGUSR2, lambda *_: server.release_estop())
    signal.signal(signal.SIGTERM, lambda *_: server.shutdown())  # stop cleanly: hold, close, print the counters
    print(f"serve-twin: scenario {scn.name} ({scn.task}, {scn.episodes} episodes, one per reset) on {server.address}"
          f"{' with CURVE' if server.secure else ' (loopback, no keys)'}; twin-only: stages, expert; "
          f"e-stop: kill -USR1 {__import__('os').getpid()}, release: -USR2; Ctrl-C stops", flush=True)
    try:
        server.serve(duration=args.duration)
    except KeyboardInterrupt:
        pass
    finally:
        server.backend.close()
        print(f"serve-twin: {server.summary()}", flush=True)
    return 0


def add_make_keys(sub) -> None:
    p = _sub(sub, "make-keys", "write a CURVE server and client key pair for the robot link (and authorize the client)",
             "msarnn make-keys keys/")
    p.add_argument("folder")
    p.add_argument("--overwrite", action="store_true", help="replace existing keys (their clients are locked out)")
    p.set_defaults(func=_cmd_make_keys)


def _cmd_make_keys(args) -> int:
    from robot_hal.zmq_keys import make_keys

    folder = make_keys(args.folder, overwrite=args.overwrite)
    print(f"wrote {folder}/server.key(_secret), {folder}/client.key(_secret), {folder}/authorized/client.key\n"
          f"server: msarnn serve-twin --keys {folder} ...;  robot config: [transport] server_key = "
          f'"{folder}/server.key", client_key = "{folder}/client.key_secret"')
    return 0


def add_sweep(sub) -> None:
    p = _sub(sub, "sweep", "run a sweep (scenarios × policies) on a process pool or Ray; resumable; writes the report",
             "msarnn sweep scenarios/sweeps/table3.toml --out runs/table3 --workers 2 --resume\n"
             "  msarnn sweep scenarios/sweeps/table3.toml --out runs/table3 --backend ray --address auto --resume")
    p.add_argument("sweep", help="sweep TOML (docs/scenarios.md)")
    p.add_argument("--out", required=True)
    p.add_argument("--workers", type=count(1, 256), default=None, help="worker processes (default: CPU count)")
    p.add_argument("--resume", action="store_true",
                   help="run only the episodes not yet recorded in --out (refused when its records' fingerprints differ)")
    p.add_argument("--overwrite", action="store_true", help="replace the results of an earlier run in --out (other files kept)")
    p.add_argument("--episodes", type=count(1, 100_000), default=None, help="override every scenario's episode count")
    p.add_argument("--videos", type=count(0), default=0, help="write MP4s for the first N episodes")
    p.add_argument("--policies", type=names, default=None, metavar="NAME,...",
                   help="run only these policies of the sweep (comma-separated names)")
    p.add_argument("--traces", action="store_true",
                   help="also write per-step points and motor-LSTM states to OUT/traces/*.npz (for `msarnn pca`)")
    p.add_argument("--backend", choices=["pool", "ray"], default="pool",
                   help="pool: worker processes on this machine (default); ray: Ray tasks (pip install -e '.[ray]')")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="--backend ray: a running cluster ('auto' on one of its nodes, or ray://HOST:10001); "
                        "default: start a local Ray instance")
    p.set_defaults(func=_cmd_sweep)


def _cmd_sweep(args) -> int:
    from studies.sweep import run_sweep

    _prepare_out(Path(args.out), args, "sweep")
    rows = run_sweep(args.sweep, args.out, workers=args.workers, resume=args.resume, episodes=args.episodes,
                     videos=args.videos, policies=args.policies, traces=args.traces, backend=args.backend,
                     address=args.address)
    _print_rows(rows, args.out)
    print(f"report: {Path(args.out) / 'report.md'}  chart: {Path(args.out) / 'report.png'}")
    return 0


def add_report(sub) -> None:
    p = _sub(sub, "report", "write report.md (k/n, rate, 99% Wilson CI per stage) embedding report.png (stage bars, "
                            "intervals and the paper's figure per cell) and summary.json",
             "msarnn report runs/table3")
    p.add_argument("run", help="a run folder holding episodes.jsonl")
    p.set_defaults(func=_cmd_report)


def _cmd_report(args) -> int:
    from studies.report import write_report

    rows = write_report(args.run)
    _print_rows(rows, args.run)
    print(f"wrote {Path(args.run) / 'report.md'}, {Path(args.run) / 'report.png'}, {Path(args.run) / 'summary.json'}")
    return 0


def add_pca(sub) -> None:
    p = _sub(sub, "pca", "PCA of the low-level motor LSTM's hidden states by start position (paper Fig. 10)",
             "msarnn pca runs/pca --task place_coffee --out docs/results/pca_place_coffee.png")
    p.add_argument("runs", nargs="+", help="run folders of `msarnn sweep ... --traces`")
    p.add_argument("--task", required=True)
    p.add_argument("--condition", default=None, help="only episodes of this scenario (default: all)")
    p.add_argument("--out", required=True, help="PNG to write")
    p.add_argument("--overwrite", action="store_true", help="replace --out when it exists")
    p.add_argument("--window", type=count(1), default=50, help="steps averaged for the offset fit (default 50)")
    p.add_argument("--episodes", type=count(1), default=None,
                   help="only episode indices below N (same scenes for every policy)")
    p.set_defaults(func=_cmd_pca)


def _cmd_pca(args) -> int:
    from studies.analysis import load_traces, motor_state_pca, plot_pca, summary_lines

    if Path(args.out).suffix != ".png":
        raise InputError(f"--out {args.out}: suffix {Path(args.out).suffix or '(none)'!r} is not allowed; allowed: .png")
    check_new_file(Path(args.out), "--out", args.overwrite)
    traces = load_traces(args.runs, task=args.task, condition=args.condition, episodes=args.episodes)
    if not traces:
        from studies.analysis import why_no_traces

        raise InputError(why_no_traces(args.runs, args.task, args.condition, args.episodes))
    results = {name: motor_state_pca(eps, window=args.window) for name, eps in traces.items()}
    plot_pca(results, args.out, title=f"{args.task}: motor-LSTM hidden states (PCA)")
    print("\n".join(summary_lines(results)))
    print(f"wrote {args.out}")
    return 0


def add_look(sub) -> None:
    p = _sub(sub, "look", "does a policy use its cameras? object swap, attention tracking, closed loop from random starts",
             "msarnn look --policy checkpoints/take_kettle/msa --out runs/look/take_kettle.json")
    p.add_argument("--policy", required=True, help="an MSARNN checkpoint (folder or .json)")
    p.add_argument("--pairs", type=count(1, 1000), default=4, help="object-swap pairs (default 4)")
    p.add_argument("--episodes", type=count(0, 100_000), default=10,
                   help="closed-loop episodes from random starts (0: skip; default 10)")
    p.add_argument("--scenario", default=None, help="closed-loop scenario (default scenarios/<task>/random_start.toml)")
    p.add_argument("--workers", type=count(1, 256), default=2, help="worker processes (default 2)")
    p.add_argument("--seed", type=count(0), default=0, help="seed of the swap pairs")
    p.add_argument("--out", default=None, help="also write the full report as JSON here")
    p.add_argument("--overwrite", action="store_true", help="replace --out when it exists")
    p.set_defaults(func=_cmd_look)


def _cmd_look(args) -> int:
    from studies.look import format_report, look_check

    if args.out:
        check_new_file(Path(args.out), "--out", args.overwrite)
    report = look_check(args.policy, pairs=args.pairs, closed_loop_episodes=args.episodes, workers=args.workers,
                        seed=args.seed, scenario=args.scenario, log=lambda s: print(f"[msarnn look] {s}", flush=True))
    print(format_report(report))
    if args.out:
        from dataio.atomic import atomic_write_text

        atomic_write_text(args.out, json.dumps(report, indent=1))
        print(f"wrote {args.out}")
    return 0


def add_export(sub) -> None:
    p = _sub(sub, "export", "export the online policy's step as ONNX, to deploy without torch (msarnn.onnx_export)",
             "msarnn export --policy checkpoints/take_kettle/msa --onnx take_kettle.onnx")
    p.add_argument("--policy", required=True, help="an MSARNN checkpoint (folder or .json)")
    p.add_argument("--onnx", required=True, metavar="FILE", help="the .onnx file to write")
    p.add_argument("--overwrite", action="store_true", help="replace FILE when it exists")
    p.set_defaults(func=_cmd_export)


def _cmd_export(args) -> int:
    try:
        from msarnn.onnx_export import export_onnx
        import onnx  # noqa: F401
    except ImportError as e:
        raise InputError(f"msarnn export needs onnx and onnxruntime ({e.name} missing): pip install -e '.[deploy]'") from None
    from studies.policies import resolve_checkpoint

    out = Path(args.onnx)
    if out.suffix != ".onnx":
        raise InputError(f"--onnx {out}: allowed: a file name ending in .onnx")
    check_new_file(out, "--onnx", args.overwrite)
    meta = export_onnx(resolve_checkpoint(args.policy), out)
    print(f"wrote {out} ({meta['variant']}, task {meta['task']}, input {meta['image_size'][0]}×{meta['image_size'][1]}); "
          f"run it with msarnn.onnx_export.OnnxPolicy (onnxruntime, no torch)")
    return 0


def add_demo(sub) -> None:
    p = _sub(sub, "demo", "the main job: a short sweep across the disturbance conditions on the headless twin",
             "msarnn demo --out runs/demo --workers 2")
    p.add_argument("--out", default=None,
                   help="run folder (default: runs/demo, or runs/demo-2, -3, ... when that already holds a run)")
    p.add_argument("--workers", type=count(1, 256), default=None, help="worker processes (default: CPU count)")
    p.add_argument("--sweep", default=None, help="sweep file (default: scenarios/sweeps/demo.toml)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the results of an earlier run in --out (other files there are kept)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted demo in --out")
    p.set_defaults(func=_cmd_demo)


def _cmd_demo(args) -> int:
    from studies.demo import demo_sweeps
    from studies.sweep import run_sweep

    sweeps = demo_sweeps(args.sweep)
    out = Path(args.out) if args.out is not None else _fresh_demo_folder(Path("runs"), resume=args.resume)
    _prepare_out(out, args, "demo")
    print(f"msarnn demo: writing to {out}")
    for sw in sweeps:
        tasks = sorted({s.task for s in sw.scenarios})
        print(f"msarnn demo: {sw.policies[0].name} on {len(sw.scenarios)} scenarios ({', '.join(tasks)}), "
              f"headless twin")
    if len(sweeps) == 1:
        print("msarnn demo: no shipped MSARNN checkpoint found under checkpoints/; the scripted expert runs alone")
    rows = None
    for i, sw in enumerate(sweeps):  # one folder, one report: later sweeps resume into it
        rows = run_sweep(sw, out, workers=args.workers, resume=args.resume or i > 0, videos=1, title="msarnn demo",
                         others=tuple(p.name for s in sweeps for p in s.policies))
    _print_rows(rows, out)
    videos = sorted((out / "videos").glob("*.mp4"))
    print(f"report: {out / 'report.md'}\nchart:  {out / 'report.png'}")
    for v in videos:
        print(f"video:  {v}")
    return 0


def _cmd_eval_robot(args) -> int:
    from studies.policies import policy_name
    from studies.remote_eval import run_remote_eval
    from studies.scenario import load_scenario

    for flag in ("video", "traces", "rerun"):
        if getattr(args, flag):
            print(f"msarnn eval: error: --{flag} is not available with --robot", file=sys.stderr)
            return 2
    scn = load_scenario(args.scenario)
    name = policy_name(args.policy)
    out = Path(args.out or f"runs/eval-robot/{scn.task}-{scn.name}-{name}")
    _prepare_out(out, args, "eval")
    rows = run_remote_eval(args.robot, args.policy, args.scenario, out, episodes=args.episodes, resume=args.resume)
    _print_rows(rows, out)
    print(f"episodes: {out / 'episodes.jsonl'}  summary: {out / 'summary.json'}")
    return 0


def _print_rows(rows, out) -> None:
    from studies.report import to_markdown

    print(to_markdown(rows, title=f"Results ({out})"))


def _fresh_demo_folder(root: Path, resume: bool = False) -> Path:
    """The demo's default folder: runs/demo, or the first runs/demo-N that holds no run yet, so running
    the README's main command again never deletes nor refuses (with --resume: the newest one)."""
    from studies.report import EPISODES_FILE

    candidates = [root / "demo"] + [root / f"demo-{n}" for n in range(2, 10_000)]
    used = [c for c in candidates if (c / EPISODES_FILE).exists()]
    if resume and used:
        return used[-1]
    return next(c for c in candidates if not (c / EPISODES_FILE).exists())


def _prepare_out(out: Path, args, command: str) -> None:
    from studies.runfolder import prepare_run_folder

    removed = prepare_run_folder(out, resume=args.resume, overwrite=args.overwrite)
    if removed:
        print(f"msarnn {command}: --overwrite: removed {len(removed)} result files of the earlier run in {out} (others kept)")


COMMANDS = (add_eval, add_serve_twin, add_make_keys, add_sweep, add_report, add_pca, add_look, add_export, add_demo)
