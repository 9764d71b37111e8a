"""Closed-loop evaluation episodes: a scenario episode × a policy → one record (and optionally a video).

    spec = load_scenario("scenarios/take_kettle/low_light.toml").episode(4)
    rec = run_scenario_episode(spec, policy_ref="expert", policy_name="expert", video_path=None)
    # rec: {"task", "condition", "policy", "episode", "seed", "stages": {name: bool}, "success",
    #       "movement_distance_m", "tcp_distance_m", "latency_ms": {...}, "refused", "clipped", ...}

The loop is the one every policy and robot shares (`robot_hal.loop.run_episode` via
`sim.episode.run_task_episode`): observe → policy → safety → ruckig servo → twin, at 10 Hz.
A policy reference is "expert" (the task's scripted expert, privileged state), a checkpoint path of
any registered policy kind (`studies.policies`; one CPU thread, loaded once per process), or an
object with `make(world, base)` that builds one in the worker (studies.dagger.Takeover: the learner,
then the expert).

This is the one episode runner: sweeps call it per (scenario episode × policy), collection per
(attempt spec × expert × recorder) with a `recorder` (studies.collect.EpisodeWriter: what is written
per step) and `visuals=False` (demonstrations are recorded in the plain twin scene). A recorder has
`open(world)` → a live recording with `wrap(policy)` (to see each observation the policy is given),
`on_step(t, obs, action, result, flags)` after each control step and `close(episode)` at the end,
while the world still exists.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from studies.policies import make_policy, needs_images
from studies.scenario import EpisodeSpec

TRACE_KEYS = ("points_left", "points_right", "h_motor")


class KeypointRecorder:
    """Wraps a policy: appends the task keypoints' image positions (2, K, 2) (robot.project: row, col in
    [0, 1] per eye) at every observation it is given, before the policy acts on it; with `anchors`, the
    task's anchor keypoints after them (2, K + A, 2; Task.anchor_keypoints)."""

    def __init__(self, policy, world, rows: list, anchors: bool = False) -> None:
        self.policy, self.world, self.rows, self.anchors = policy, world, rows, anchors

    def reset(self) -> None:
        self.policy.reset()

    def step(self, obs):
        task = self.world.task
        points = np.concatenate([task.keypoints(), task.anchor_keypoints()]) if self.anchors else task.keypoints()
        self.rows.append(self.world.robot.project(points))
        return self.policy.step(obs)


def run_scenario_episode(spec: EpisodeSpec, policy_ref, policy_name: str | None = None,
                         video_path: str | Path | None = None, base: Path | None = None,
                         trace_path: str | Path | None = None, recorder=None, visuals: bool = True) -> dict:
    """Run one scenario episode with one policy; returns the episode record (docs/scenarios.md).
    `recorder` and `visuals`: the module docstring (collection).

    `trace_path`: also write an .npz of per-step arrays (T steps): motor (T, D) observed R_t,
    target (T, D) commanded, stages (T, S), keypoints_px (T, 2, K, 2) the task keypoints' image
    positions in each eye when images are rendered, and, for an MSARNN policy, points_left /
    points_right (T, N, 2) and h_motor (T, H) — the low-level motor LSTM's hidden state (paper Fig. 10)."""
    from sim.episode import run_task_episode, scenario_world

    t0 = time.perf_counter()
    frames: list[np.ndarray] = []
    trace: dict[str, list] = {"motor": [], "target": [], "stages": [], **{k: [] for k in TRACE_KEYS}}
    tcp_path = [0.0]
    last_tcp: list = [None]
    closest = [float("inf")]  # nearest approach of the TCP to the task's keypoints (what the expert acts on)

    # the scripted expert reads privileged state, not images: skip rendering unless a video is wanted
    builds_itself = not isinstance(policy_ref, str)
    render = builds_itself or needs_images(policy_ref) or video_path is not None or recorder is not None
    with scenario_world(spec, render=render, visuals=visuals) as world:
        policy = policy_ref.make(world, base) if builds_itself else make_policy(policy_ref, world, base)
        recording = recorder.open(world) if recorder is not None else None
        if recording is not None:
            policy = recording.wrap(policy)
        keypoints_px: list = []
        if trace_path is not None and render:  # where the task's keypoints are in the images the policy sees
            policy = KeypointRecorder(policy, world, keypoints_px)
        rate_hz = 1.0 / world.robot.control_period  # the video plays at the rate the robot ran

        def on_step(t, obs, action, res, flags):
            if recording is not None:
                recording.on_step(t, obs, action, res, flags)
            pos = np.asarray(world.robot.link_pose("r_tcp")[0])
            if last_tcp[0] is not None:
                tcp_path[0] += float(np.linalg.norm(pos - last_tcp[0]))
            last_tcp[0] = pos
            keypoints = world.task.keypoints()
            if len(keypoints):
                closest[0] = min(closest[0], float(np.linalg.norm(keypoints - pos, axis=1).min()))
            if trace_path is not None:
                info = action.info or {}
                trace["motor"].append(np.asarray(obs.motor, dtype=np.float32))
                trace["target"].append(np.asarray(action.target, dtype=np.float32))
                trace["stages"].append(np.asarray(flags, dtype=bool))
                for k in TRACE_KEYS:
                    if info.get(k) is not None:
                        trace[k].append(np.asarray(info[k], dtype=np.float32))
            if video_path is not None:
                from studies.video import compose_frame

                info = action.info or {}
                frames.append(compose_frame(
                    obs.left, obs.right, dict(zip(world.task.stage_names, map(bool, flags))), step=t,
                    points={"left": info.get("points_left"), "right": info.get("points_right")},
                    predicted={"left": info.get("pred_points_left"), "right": info.get("pred_points_right")},
                    title=f"{spec.task} {spec.label} {policy_name or policy_ref}"))

        ep = run_task_episode(world, policy, spec.horizon, on_step=on_step)
        if recording is not None:
            recording.close(ep)
    if video_path is not None and frames:
        from studies.video import write_mp4

        write_mp4(frames, video_path, fps=rate_hz)
    if trace_path is not None:
        if keypoints_px and len(keypoints_px) == len(trace["motor"]):
            trace["keypoints_px"] = [np.asarray(k, dtype=np.float32) for k in keypoints_px]
        _write_trace(trace_path, {k: np.stack(v) for k, v in trace.items() if v}, spec)
    return episode_record(spec, str(policy_ref), policy_name, ep.stages(), ep.success, ep.log, tcp_path[0],
                          time.perf_counter() - t0, video=str(video_path) if video_path is not None and frames else None,
                          trace=str(trace_path) if trace_path is not None else None,
                          closest_keypoint_m=closest[0] if np.isfinite(closest[0]) else None,
                          body_contact_steps=ep.body_contact_steps)


def episode_record(spec: EpisodeSpec, policy_ref: str, policy_name: str | None, stages: dict[str, bool], success: bool,
                   log, tcp_distance_m: float, duration_s: float, video: str | None = None,
                   trace: str | None = None, closest_keypoint_m: float | None = None,
                   body_contact_steps: int | None = None) -> dict:
    """The episode record (docs/scenarios.md) from one episode's outcome and its robot_hal.loop.EpisodeLog;
    the in-process runner and the networked one (studies.remote_eval) both write it. `closest_keypoint_m`:
    the TCP's nearest approach to the task's keypoints over the episode (twin-only; None without them);
    `body_contact_steps`: control steps that ended with the robot's chassis, torso or head touching the table or
    a task object (twin-only, `sim.world.World.body_contact`; None where the runner cannot see contacts)."""
    lat = log.latency * 1e3
    return {
        "task": spec.task,
        "condition": spec.scenario,
        "label": spec.label,
        "policy": policy_name or policy_ref,
        "policy_ref": policy_ref,
        "episode": spec.episode,
        "seed": spec.seed,
        "start_distance": spec.start_distance,
        "lateral_offset": spec.lateral_offset,
        "start_kind": spec.start_kind,
        "placement": spec.placement,
        "placement_kind": spec.placement_kind,
        "horizon": spec.horizon,
        "stages": dict(stages),
        "success": bool(success),
        "movement_distance_m": round(log.base_distance, 5),
        "arm_distance_rad": round(log.arm_distance, 5),
        "tcp_distance_m": round(tcp_distance_m, 5),
        "closest_keypoint_m": None if closest_keypoint_m is None else round(closest_keypoint_m, 5),
        "latency_ms": {"mean": float(lat.mean()), "std": float(lat.std(ddof=1)) if len(lat) > 1 else 0.0,
                       "n": int(len(lat)), "p50": float(np.median(lat)), "max": float(lat.max())},
        "latency_ms_mean": float(lat.mean()),
        "refused": log.n_refused,
        "clipped": log.n_clipped,
        "body_contact_steps": body_contact_steps,
        "duration_s": round(duration_s, 3),
        "video": video,
        "trace": trace,
    }


def _write_trace(path: str | Path, arrays: dict[str, np.ndarray], spec: EpisodeSpec) -> None:
    """Atomic .npz write (a killed sweep never leaves a half file that a resume would trust)."""
    from dataio.atomic import atomic_file

    with atomic_file(path) as f:
        np.savez_compressed(f, lateral_offset=np.float64(spec.lateral_offset),
                            start_distance=np.float64(spec.start_distance), **arrays)
