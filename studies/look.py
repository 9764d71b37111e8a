"""`msarnn look --policy CKPT`: does a policy use its cameras? Three measured answers in a few minutes.

    report = look_check("checkpoints/take_kettle/msa", pairs=4, closed_loop=10, workers=2)
    print(format_report(report))

1. **Object swap** (`swap_check`). For each pair, one task seed and one start, two object placements
   A and B (left and right of centre). The expert's demonstration for A gives a robot trajectory
   q^A_t; the scene is then rendered twice along that *same* trajectory (the robot teleported to
   q^A_t at each step, no physics, so the objects stay where they were placed): once with the
   objects at A, once at B. Only the object differs between the two image sequences; the robot's
   own body does not (a swap of whole recorded episodes would leak the other demonstration's arm
   motion through the images). The policy then generates its motion free-running from the same
   start state (its own target fed back as the next motor input), once per image sequence: g^A, g^B.
       ratio     = mean_t |g^B_t − g^A_t| / mean_t |q^B_t − q^A_t|      (normalized units, arm + base)
       direction = cos(g^B − g^A, q^B − q^A)                            (over all steps and DoF)
   q^B is the expert's demonstration for B. A blind policy gives ratio 0 exactly; a policy that
   moves as the expert would gives ratio ≈ 1 and direction ≈ 1. Steps: until either demonstration
   first touches the object (its first stage flag), at most `max_steps`.
   Measured twice: with the objects moved sideways (`axis="lateral"`, the summary) and moved in depth,
   towards or away from the robot by the same amounts (`axis="depth"`, `report["depth"]`): a policy
   can follow an object across the image and still stop at the demonstrations' mean distance from it.
2. **Attention tracking** (same renders, images A): for each task keypoint (sim.tasks Task.keypoints:
   the part the expert acts on) and eye, the attention point nearest to it on average: its mean
   pixel error (in the 256×128 camera image) and the Pearson correlation of its column and row with
   the keypoint's over the steps. And at t = 0, before anything moves, how far the points move when
   only the object moves: mean over points of |P^B_0 − P^A_0| against the keypoint's own shift
   (a point that encodes the object shifts by about as much as the object's image does).
3. **Closed loop** from random starts (`scenarios/<task>/random_start.toml`: lateral start in
   [−15, +15] cm, placement in [−5, +5] cm): k/n final-stage successes with a 99% Wilson interval.

Seeds: pair i uses np.random.default_rng([seed, i]); the closed-loop episodes are the scenario's own.
Twin-only: it needs privileged state (the expert, keypoints) and re-renders the scene.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robot_hal.interface import Observation
from dataio.errors import InputError

PROJECT_ROOT = Path(__file__).resolve().parents[1]
ARM_BASE = np.r_[0:7, 9:12]  # DoF compared: the 7 arm joints and the base (x, y, yaw)


@dataclass(frozen=True)
class SwapPair:
    seed: int
    lateral: float
    placement_a: float
    placement_b: float


SWAP_AXES = ("lateral", "depth")


def swap_pairs(pairs: int, seed: int) -> list[SwapPair]:
    """Pair i: a task seed, a lateral start in [−0.15, 0.15] m, placements A in [−0.05, −0.02], B in [0.02, 0.05]."""
    out = []
    for i in range(pairs):
        rng = np.random.default_rng([seed, i])
        out.append(SwapPair(seed=int(rng.integers(0, 2**31 - 1)), lateral=float(rng.uniform(-0.15, 0.15)),
                            placement_a=float(rng.uniform(-0.05, -0.02)), placement_b=float(rng.uniform(0.02, 0.05))))
    return out


def _task_config(pair: SwapPair, placement: float, start_distance: float = 0.5, axis: str = "lateral"):
    """The pair's task config with every task object moved by `placement` [m]: sideways (world y, the
    robot's left) for axis "lateral", towards the robot's heading (world x) for "depth"."""
    from sim.tasks import TaskConfig

    if axis not in SWAP_AXES:
        raise ValueError(f"swap axis {axis!r} not in {list(SWAP_AXES)}")
    offset = (0.0, placement) if axis == "lateral" else (placement, 0.0)
    return TaskConfig(start_distance=start_distance, lateral_offset=pair.lateral, object_offset=offset)


def expert_motion(task: str, pair: SwapPair, placement: float, steps: int, axis: str = "lateral") -> tuple[np.ndarray, int]:
    """The expert's observed motor vectors (steps, 13) for this placement, and the first step with a stage flag."""
    from sim.episode import run_task_episode
    from sim.world import World, WorldConfig

    motors, first = [], [steps]

    def record(t, obs, action, res, flags):
        motors.append(np.asarray(obs.motor, dtype=np.float64))
        if flags.any() and first[0] == steps:
            first[0] = t

    with World(WorldConfig(task=task, seed=pair.seed, task_config=_task_config(pair, placement, axis=axis),
                           render=False)) as world:
        run_task_episode(world, world.task.make_expert(), steps, on_step=record)
    return np.stack(motors), first[0]


def replay_render(task: str, pair: SwapPair, placement: float, motion: np.ndarray, axis: str = "lateral"):
    """Render the scene with the objects at `placement` while the robot is teleported along `motion` (T, 13).
    Returns left, right (T, H, W, 3) uint8 and the keypoints' image positions (T, 2, K, 2)."""
    from sim.world import World, WorldConfig

    lefts, rights, kps = [], [], []
    with World(WorldConfig(task=task, seed=pair.seed, task_config=_task_config(pair, placement, axis=axis),
                           render=True)) as world:
        world.reset()
        robot = world.robot
        for q in motion:
            obs = robot.reset(np.clip(q, robot.spec.lower, robot.spec.upper))
            lefts.append(obs.left)
            rights.append(obs.right)
            kps.append(robot.project(world.task.keypoints()))
    return np.stack(lefts), np.stack(rights), np.stack(kps)


def free_run(policy, left: np.ndarray, right: np.ndarray, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run `policy` over the image sequences with its own targets fed back as the motor input.
    Returns the generated targets (T, 13) and the attention points (T, N, 2) of each eye."""
    policy.reset()
    motor = np.asarray(q0, dtype=np.float64).copy()
    targets, pl, pr = [], [], []
    for t in range(len(left)):
        obs = Observation.from_motor(left[t], right[t], motor, timestamp=0.1 * t)
        action = policy.step(obs)
        targets.append(np.asarray(action.target, dtype=np.float64))
        pl.append(np.asarray(action.info.get("points_left", np.full((0, 2), np.nan))))
        pr.append(np.asarray(action.info.get("points_right", np.full((0, 2), np.nan))))
        motor = targets[-1]
    return np.stack(targets), np.stack(pl), np.stack(pr)


def _pearson(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a - a.mean(), b - b.mean()
    den = float(np.sqrt((a * a).sum() * (b * b).sum()))
    return float((a * b).sum() / den) if den > 1e-12 else 0.0


def _pixel_scale() -> np.ndarray:
    """(row, col) scale of the camera image: points in [0, 1] → pixels (H - 1, W - 1), from the URDF."""
    from robot_hal.urdf_spec import load_robot_spec

    spec = load_robot_spec()
    return np.array([spec.camera_height - 1.0, spec.camera_width - 1.0])


PIXELS = _pixel_scale()


def tracking(points: list[np.ndarray], keypoints: np.ndarray) -> list[dict]:
    """points: [left (T, N, 2), right (T, N, 2)]; keypoints (T, 2, K, 2). Per keypoint and eye: the
    nearest attention point on average, its mean pixel error and the row/col correlations."""
    out = []
    for k in range(keypoints.shape[2]):
        for eye, name in enumerate(("left", "right")):
            kp = keypoints[:, eye, k]                      # (T, 2)
            ok = np.isfinite(kp).all(-1) & (kp >= 0).all(-1) & (kp <= 1).all(-1)
            pts = points[eye]
            if ok.sum() < 3 or pts.shape[1] == 0:
                continue
            err = np.linalg.norm((pts[ok] - kp[ok, None]) * PIXELS, axis=-1).mean(0)   # (N,)
            n = int(np.argmin(err))
            out.append({"keypoint": k, "eye": name, "point": n, "px_error": float(err[n]),
                        "corr_col": _pearson(pts[ok, n, 1], kp[ok, 1]), "corr_row": _pearson(pts[ok, n, 0], kp[ok, 0]),
                        "point_std_px": float(np.linalg.norm(pts[ok, n].std(0) * PIXELS))})
    return out


def swap_check(policy, task: str, pairs: int = 4, seed: int = 0, max_steps: int = 80,
               log=lambda s: None, axis: str = "lateral") -> dict:
    """The object-swap and tracking measurements over `pairs` pairs, the objects moved along `axis`
    (see the module docstring)."""
    std = np.asarray(policy.normalizer.std, dtype=np.float64)
    rows = []
    for i, pair in enumerate(swap_pairs(pairs, seed)):
        t0 = time.perf_counter()
        qa, first_a = expert_motion(task, pair, pair.placement_a, max_steps, axis)
        qb, first_b = expert_motion(task, pair, pair.placement_b, max_steps, axis)
        steps = max(10, min(first_a, first_b, max_steps))
        qa, qb = qa[:steps], qb[:steps]
        la, ra, kpa = replay_render(task, pair, pair.placement_a, qa, axis)
        lb, rb, kpb = replay_render(task, pair, pair.placement_b, qa, axis)   # the same robot motion: only the object moved
        ga, pla, pra = free_run(policy, la, ra, qa[0])
        gb, plb, prb = free_run(policy, lb, rb, qa[0])
        dg = ((gb - ga) / std)[:, ARM_BASE]
        # the expert's B motion against A, aligned with the generated targets (target_t ≈ R_{t+1})
        dq = ((qb[1:] - qa[1:]) / std)[:, ARM_BASE]
        dg_al = dg[:-1]
        demo = float(np.abs(dq).mean())
        ratio = float(np.abs(dg_al).mean() / demo) if demo > 0 else float("nan")
        den = float(np.linalg.norm(dg_al) * np.linalg.norm(dq))
        cos = float((dg_al * dq).sum() / den) if den > 1e-12 else 0.0
        shift_pts = float(np.mean([np.linalg.norm((pb[0] - pa[0]) * PIXELS, axis=-1).mean()
                                   for pa, pb in ((pla, plb), (pra, prb)) if pa.shape[1]]))
        kp0 = np.nan_to_num(kpb[0] - kpa[0])
        shift_kp = float(np.linalg.norm(kp0 * PIXELS, axis=-1).mean())
        track = tracking([pla, pra], kpa)
        rows.append({"pair": i, **pair.__dict__, "steps": steps, "ratio": ratio, "direction": cos,
                     "t0_point_shift_px": shift_pts, "t0_keypoint_shift_px": shift_kp, "tracking": track})
        log(f"{axis} pair {i}: ratio {ratio:.3f} direction {cos:+.2f} t0 point shift {shift_pts:.2f} px "
            f"(object {shift_kp:.1f} px), {steps} steps, {time.perf_counter() - t0:.1f} s")
    med = lambda key: float(np.median([r[key] for r in rows]))  # noqa: E731
    track_all = [t for r in rows for t in r["tracking"]]
    summary = {
        "ratio_median": med("ratio"), "direction_median": med("direction"),
        "t0_point_shift_px_median": med("t0_point_shift_px"), "t0_keypoint_shift_px_median": med("t0_keypoint_shift_px"),
        "tracking_px_error_median": float(np.median([t["px_error"] for t in track_all])) if track_all else float("nan"),
        "tracking_corr_col_median": float(np.median([t["corr_col"] for t in track_all])) if track_all else float("nan"),
    }
    summary["verdict"] = verdict(summary["ratio_median"], summary["direction_median"])
    return {"pairs": rows, "summary": summary}


def verdict(ratio: float, direction: float) -> str:
    """blind: the motion does not change when only the object moves; looks: it changes like the expert's."""
    if not np.isfinite(ratio) or ratio < 0.02:
        return "blind"
    if direction < 0.2:
        return "responds, but not towards the object"
    return "looks" if ratio >= 0.2 else "looks weakly"


def closed_loop(policy_ref: str, task: str, episodes: int, workers: int, scenario: str | Path | None = None) -> dict:
    """k/n final-stage successes on the task's random_start scenario (or `scenario`)."""
    from concurrent.futures import ProcessPoolExecutor
    import multiprocessing as mp

    from studies.report import wilson_interval
    from studies.rollout import run_scenario_episode
    from studies.scenario import load_scenario

    path = Path(scenario) if scenario else PROJECT_ROOT / "scenarios" / task / "random_start.toml"
    scn = load_scenario(path)
    if scn.task != task:
        raise InputError(f"{path}: scenario task {scn.task!r} but the policy's task is {task!r}")
    specs = scn.with_episodes(episodes).episode_specs()
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
            recs = list(pool.map(run_scenario_episode, specs, [policy_ref] * len(specs)))
    else:
        recs = [run_scenario_episode(s, policy_ref) for s in specs]
    k = sum(bool(r["success"]) for r in recs)
    lo, hi = wilson_interval(k, len(recs))
    return {"scenario": str(path), "k": k, "n": len(recs), "rate": k / len(recs), "wilson99": [lo, hi],
            "episodes": [{"lateral": r["lateral_offset"], "placement": r["placement"], "success": r["success"],
                          "stages": r["stages"]} for r in recs]}


def look_check(policy_ref: str, pairs: int = 4, closed_loop_episodes: int = 10, workers: int = 2, seed: int = 0,
               scenario: str | Path | None = None, log=print) -> dict:
    """All three measurements for one checkpoint (see the module docstring)."""
    from studies.policies import kind_of, load_policy, resolve_checkpoint

    path = resolve_checkpoint(policy_ref)
    kind = kind_of(path)
    if kind != "msarnn":  # the swap and tracking measures read attention points, which only MSARNN has
        raise InputError(f"{path}: a {kind} checkpoint; `look` measures attention points and needs an MSARNN "
                         f"checkpoint (variant msa, sa or mono), as `export` does")
    policy = load_policy(str(path))
    if policy.task is None:
        raise InputError(f"{path}: the checkpoint does not record its task; `look` needs it")
    if closed_loop_episodes > 0:  # the closed-loop scenario, checked before the swap episodes run
        from studies.scenario import load_scenario

        scn_path = Path(scenario) if scenario else PROJECT_ROOT / "scenarios" / policy.task / "random_start.toml"
        if load_scenario(scn_path).task != policy.task:
            raise InputError(f"{scn_path}: scenario task {load_scenario(scn_path).task!r} but the policy's task is {policy.task!r}")
    t0 = time.perf_counter()
    report = {"checkpoint": str(path), "task": policy.task, "seed": seed}
    report.update(swap_check(policy, policy.task, pairs=pairs, seed=seed, log=log))
    report["depth"] = swap_check(policy, policy.task, pairs=pairs, seed=seed, log=log, axis="depth")
    if closed_loop_episodes > 0:
        report["closed_loop"] = closed_loop(str(path), policy.task, closed_loop_episodes, workers, scenario)
    report["wall_s"] = round(time.perf_counter() - t0, 1)
    return report


def format_report(r: dict) -> str:
    s = r["summary"]
    lines = [f"{r['checkpoint']} ({r['task']}): {s['verdict']}",
             f"  object swap: motion ratio {s['ratio_median']:.3f} (median of {len(r['pairs'])} pairs; 0 = blind, "
             f"1 = moves as the expert), direction {s['direction_median']:+.2f}",
             f"  at t=0 the points move {s['t0_point_shift_px_median']:.2f} px when the object's image moves "
             f"{s['t0_keypoint_shift_px_median']:.1f} px",
             f"  tracking: nearest point {s['tracking_px_error_median']:.1f} px from the keypoint, "
             f"column correlation {s['tracking_corr_col_median']:+.2f}"]
    if "depth" in r:
        d = r["depth"]["summary"]
        lines.append(f"  depth swap (the objects moved towards / away from the robot): motion ratio "
                     f"{d['ratio_median']:.3f}, direction {d['direction_median']:+.2f} ({d['verdict']})")
    if "closed_loop" in r:
        c = r["closed_loop"]
        lines.append(f"  closed loop, random starts: {c['k']}/{c['n']} = {100 * c['rate']:.0f}% "
                     f"(99% CI {100 * c['wilson99'][0]:.0f}–{100 * c['wilson99'][1]:.0f}%)")
    lines.append(f"  ({r['wall_s']:.0f} s)")
    return "\n".join(lines)
