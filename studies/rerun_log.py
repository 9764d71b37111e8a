"""Episodes as Rerun recordings (.rrd): both eyes with their marks, the motor curves, stages and safety on one timeline.

    msarnn view data/take_kettle/episode_000000.npz --rerun ep0.rrd          # a demonstration
    msarnn eval --policy checkpoints/take_kettle/msa --scenario scenarios/take_kettle/nominal.toml \\
        --episodes 4 --rerun                                                 # OUT/rerun/<episode>.rrd, one per episode
    rerun ep0.rrd                                                            # open it (the viewer ships with rerun-sdk)

    log = EpisodeRecording("ep0.rrd", task="take_kettle", stage_names=("grasp", "lift"), rate_hz=10.0)
    log.step(t, left, right, motor, target, stages, points={"left": P, "right": P}, predicted=..., keypoints=K)
    log.close()                                        # the whole file written at once (atomic); nothing before

Written with Rerun's own logging API (`rerun.RecordingStream` into a memory sink, then one atomic
write), so a killed episode leaves no half file. `rerun-sdk` is an optional extra
(`pip install -e '.[rerun]'`); without it `require_rerun()` raises `RerunUnavailable`, which says so.

Entity paths (docs/scenarios.md, "Rerun recordings"); timelines `step` (control step t) and `time`
(t / control rate, seconds):

    eyes/left/image, eyes/right/image     EncodedImage (JPEG) of the (H, W) eye at step t
    eyes/<eye>/attention                  Points2D, red: the extracted attention points P_t (labels: channel)
    eyes/<eye>/predicted                  Points2D, blue: the predicted points P̂_{t+1}
    eyes/<eye>/keypoints                  Points2D, yellow: the task keypoints projected into the eye (twin-only)
    motor/<dof>/measured                  Scalars: the observed motor value R_t; <dof> one of MOTOR_LABELS
    motor/<dof>/commanded                 Scalars: the 13-D target sent at step t
    stages/<stage>                        Scalars 0/1: the task's stage flag after step t
    safety/clipped_dof                    Scalars: how many DoF safety clipped at step t (closed loop only)
    safety/refused                        Scalars 0/1: the target was refused (closed loop only)
    safety/log                            TextLog: which DoF were clipped, or the refusal
    base/path, base/pose                  LineStrips2D / Arrows2D of the base from above: (x, −y) [m] in the
                                          odometry frame, so the 2D view (y down) shows x right, y up
    episode                               TextDocument (static): task, title, the legend of the marks

Points are given as the policy reports them, normalized (row, col) ∈ [0, 1] (N, 2), and drawn at
pixel (col·(W−1), row·(H−1)) like studies.video; NaN points are skipped.
"""
from __future__ import annotations

from datetime import timedelta
from pathlib import Path

import numpy as np

from dataio.atomic import atomic_write_bytes
from robot_hal.interface import ARM, BASE_POSE, FINGERS, LIFT, MOTOR_DOF

INSTALL_HINT = "--rerun needs rerun-sdk: pip install -e '.[rerun]' (the version is pinned in constraints.txt)"
EYES = ("left", "right")
JPEG_QUALITY = 90  # eyes are 256×128: a JPEG frame is ~10 kB instead of 98 kB raw
FLUSH_ROWS = 256   # steps per chunk (a 150-step episode: one chunk per entity)

COLORS = {"attention": (255, 30, 30), "predicted": (40, 90, 255), "keypoints": (250, 210, 0),
          "measured": (30, 120, 220), "commanded": (230, 120, 20), "path": (40, 160, 60)}
LEGEND = ("red dots: attention points P_t (numbered by channel) · blue: predicted P̂_{t+1} · "
          "yellow: task keypoints (twin-only) · curves: measured R_t (blue) and commanded target (orange)")


def _motor_labels() -> tuple[str, ...]:
    """The 13 motor-vector entries as entity-path names, from robot_hal.interface's parts."""
    labels = [""] * MOTOR_DOF
    for k, i in enumerate(range(*ARM.indices(MOTOR_DOF))):
        labels[i] = f"arm_j{k + 1}"
    for name, i in zip(("finger_left", "finger_right"), range(*FINGERS.indices(MOTOR_DOF))):
        labels[i] = name
    for name, i in zip(("base_x", "base_y", "base_yaw"), range(*BASE_POSE.indices(MOTOR_DOF))):
        labels[i] = name
    labels[LIFT] = "lift"
    return tuple(labels)


MOTOR_LABELS = _motor_labels()


class RerunUnavailable(ModuleNotFoundError):
    """rerun-sdk is not installed (a user error: the message says how to install it)."""


def require_rerun():
    """The `rerun` module, or RerunUnavailable naming the extra to install."""
    try:
        import rerun
    except ImportError:
        raise RerunUnavailable(INSTALL_HINT) from None
    return rerun


def _pixels(points, h: int, w: int) -> np.ndarray:
    """Normalized (row, col) (N, 2) → finite pixel (x, y) (M, 2)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    p = p[np.isfinite(p).all(axis=1)]
    return np.stack([p[:, 1] * (w - 1), p[:, 0] * (h - 1)], axis=1)


def _blueprint():
    """The layout the viewer opens with: the eyes and the base on the left, the curves on the right."""
    import rerun.blueprint as rrb

    def curves(name: str, prefix: str) -> "rrb.TimeSeriesView":
        return rrb.TimeSeriesView(name=name, origin="motor",
                                  contents=[f"motor/{d}/**" for d in MOTOR_LABELS if d.startswith(prefix)])

    return rrb.Blueprint(rrb.Horizontal(
        rrb.Vertical(rrb.Spatial2DView(name="left eye", origin="eyes/left"),
                     rrb.Spatial2DView(name="right eye", origin="eyes/right"),
                     rrb.Spatial2DView(name="base from above (x right, y up) [m]", origin="base"),
                     rrb.TextDocumentView(name="episode", origin="episode")),
        rrb.Vertical(curves("arm [rad]", "arm_"), curves("fingers [m]", "finger_"), curves("base x, y [m], yaw [rad]", "base_"),
                     curves("lift [m]", "lift"), rrb.TimeSeriesView(name="stages", origin="stages"),
                     rrb.TimeSeriesView(name="safety", origin="safety")),
        column_shares=[2, 3]))


class EpisodeRecording:
    """One episode's .rrd, written at `close()` (module docstring: entity paths, units)."""

    def __init__(self, path: str | Path, task: str, stage_names, rate_hz: float, title: str = "") -> None:
        rr = require_rerun()
        if not rate_hz > 0:
            raise ValueError(f"{path}: rate_hz must be > 0, got {rate_hz!r}")
        self.rr, self.path = rr, Path(path)
        self.stage_names, self.rate_hz = tuple(stage_names), float(rate_hz)
        # one chunk per entity per FLUSH_ROWS steps, not per wall-clock tick: a closed-loop step takes
        # ~0.2 s, and Rerun's default 8 ms tick made a chunk (with its schema) of every log call: 5× the bytes
        self.rec = rr.RecordingStream("msarnn", recording_id=self.path.stem, batcher_config=rr.ChunkBatcherConfig(
            flush_tick=timedelta(hours=1), flush_num_rows=FLUSH_ROWS, flush_num_bytes=64 << 20))
        self._sink = self.rec.memory_recording()
        self.rec.send_blueprint(_blueprint())
        self._path_xy: list[tuple[float, float]] = []
        self.steps = 0
        log = self.rec.log
        log("episode", rr.TextDocument(f"# {task} {title}\n\n{LEGEND}\n", media_type="text/markdown"), static=True)
        for dof in MOTOR_LABELS:
            for kind in ("measured", "commanded"):
                log(f"motor/{dof}/{kind}", rr.SeriesLines(colors=COLORS[kind], names=f"{dof} {kind}"), static=True)
        for s in self.stage_names:
            log(f"stages/{s}", rr.SeriesLines(names=s), static=True)
        log("base/path", rr.LineStrips2D([], colors=COLORS["path"]), static=True)

    def step(self, t: int, left: np.ndarray, right: np.ndarray, motor, target=None, stages=None,
             points: dict | None = None, predicted: dict | None = None, keypoints=None,
             clipped=None, refused: bool | None = None) -> None:
        """Log control step t: eyes (H, W, 3) uint8 RGB; motor / target (13,); stages (K,) bool;
        points / predicted {"left": (N, 2), "right": (N, 2)} normalized; keypoints (2, K, 2)
        normalized (left, right) or None; clipped (13,) bool and refused (closed loop only)."""
        import cv2

        rr, log = self.rr, self.rec.log
        self.rec.set_time("step", sequence=int(t))
        self.rec.set_time("time", duration=float(t) / self.rate_hz)
        for e, (side, img) in enumerate(zip(EYES, (left, right))):
            h, w = img.shape[:2]
            ok, jpg = cv2.imencode(".jpg", cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2BGR),
                                   [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
            if not ok:
                raise RuntimeError(f"{self.path}: step {t}: could not encode the {side} image as JPEG")
            log(f"eyes/{side}/image", rr.EncodedImage(contents=jpg.tobytes(), media_type="image/jpeg"))
            for name, pts in (("attention", (points or {}).get(side)), ("predicted", (predicted or {}).get(side))):
                if pts is not None:
                    px = _pixels(pts, h, w)
                    labels = [str(k) for k in range(len(px))] if name == "attention" else None
                    log(f"eyes/{side}/{name}", rr.Points2D(px, colors=COLORS[name], radii=2.5 if name == "attention" else 5.0,
                                                          labels=labels))
            if keypoints is not None:
                log(f"eyes/{side}/keypoints", rr.Points2D(_pixels(np.asarray(keypoints)[e], h, w),
                                                         colors=COLORS["keypoints"], radii=3.0))
        motor = np.asarray(motor, dtype=np.float64).reshape(MOTOR_DOF)
        target = None if target is None else np.asarray(target, dtype=np.float64).reshape(MOTOR_DOF)
        for i, dof in enumerate(MOTOR_LABELS):
            log(f"motor/{dof}/measured", rr.Scalars(motor[i]))
            if target is not None:
                log(f"motor/{dof}/commanded", rr.Scalars(target[i]))
        for s, v in zip(self.stage_names, np.asarray(stages if stages is not None else [], dtype=bool)):
            log(f"stages/{s}", rr.Scalars(float(v)))
        if clipped is not None or refused is not None:
            which = [MOTOR_LABELS[i] for i in np.flatnonzero(np.asarray(clipped if clipped is not None else [], dtype=bool))]
            log("safety/clipped_dof", rr.Scalars(float(len(which))))
            log("safety/refused", rr.Scalars(float(bool(refused))))
            if refused:
                log("safety/log", rr.TextLog("target refused (the robot held)", level="WARN"))
            elif which:
                log("safety/log", rr.TextLog("clipped " + ", ".join(which), level="INFO"))
        x, y, yaw = motor[BASE_POSE]
        self._path_xy.append((x, -y))
        log("base/path", rr.LineStrips2D([self._path_xy], colors=COLORS["path"]))
        log("base/pose", rr.Arrows2D(origins=[(x, -y)], vectors=[(0.1 * np.cos(yaw), -0.1 * np.sin(yaw))]))
        self.steps += 1

    def close(self) -> Path:
        """Write the recording to `path` (atomic) and return the path."""
        if self.steps == 0:
            raise ValueError(f"{self.path}: no steps to record")
        self.rec.flush()
        data = self._sink.drain_as_bytes()
        atomic_write_bytes(self.path, data)
        return self.path


def write_dataset_episode(episode, path: str | Path) -> Path:
    """A stored demonstration (dataio.dataset.Episode) as one .rrd: eyes, motor and target, stages,
    and the task keypoints when the episode holds them (`keypoints_px`, twin-only)."""
    meta = episode.meta
    log = EpisodeRecording(path, meta["task"], meta["stage_names"], float(meta["control_rate_hz"]),
                           title=f"demonstration, seed {meta['seed']}")
    kp = episode.keypoints_px
    for t in range(episode.length):
        log.step(t, episode.left[t], episode.right[t], episode.motor[t], episode.target[t], episode.stages[t],
                 keypoints=None if kp is None else kp[t])
    return log.close()


class RerunRecorder:
    """The rollout recorder (studies.rollout: `open(world)` → recording with `wrap`, `on_step`, `close`)
    that writes one closed-loop episode as an .rrd: attention points from the policy's `action.info`,
    keypoints projected by the twin, safety from the robot's CommandResult."""

    def __init__(self, path: str | Path, task: str, title: str = "") -> None:
        require_rerun()
        self.path, self.task, self.title = Path(path), task, title

    def open(self, world) -> "_Recording":
        return _Recording(self, world)


class _Recording:
    def __init__(self, recorder: RerunRecorder, world) -> None:
        self.world = world
        self.log = EpisodeRecording(recorder.path, recorder.task, world.task.stage_names,
                                    1.0 / world.robot.control_period, title=recorder.title)

    def wrap(self, policy):
        return policy

    def on_step(self, t, obs, action, res, flags) -> None:
        info = action.info or {}
        kp = self.world.task.keypoints()
        self.log.step(t, obs.left, obs.right, obs.motor, action.target, flags,
                      points={e: info.get(f"points_{e}") for e in EYES},
                      predicted={e: info.get(f"pred_points_{e}") for e in EYES},
                      keypoints=self.world.robot.project(kp) if len(kp) else None,
                      clipped=res.clipped, refused=res.refused)

    def close(self, episode) -> None:
        self.log.close()
