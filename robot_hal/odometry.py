"""The odometry frame: the base pose relative to where the episode started, as a mobile base reports it.

    m_start = to_start_frame(motor, origin)      # (..., 13) world-frame base pose → relative to origin (x0, y0, yaw0)
    motor   = from_start_frame(m_start, origin)  # the inverse

`BaseCodec` (below) is the one place a model's view of the base is made from observations and turned
back into a target (frame "world"/"start", representation "pose"/"velocity").

`origin` is the base pose (BASE_POSE: x, y, yaw) at the episode's first observation. Only the base
pose changes; the arm, fingers and lift pass through. Used by training (msarnn.data), every deployed
policy and the Gymnasium environments (studies.envs).
"""
from __future__ import annotations

import numpy as np

from robot_hal.interface import BASE_X, BASE_Y, BASE_YAW

BASE_FRAMES = ("world", "start")


def into_frame(yaw, dx, dy) -> tuple:
    """A world-frame vector (dx, dy) expressed in the frame of heading `yaw`: (forward, left)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return c * dx + s * dy, -s * dx + c * dy


def to_start_frame(motor: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """(..., 13) motor vectors with the base pose in the world frame → the base pose (x, y, yaw)
    relative to `origin` = (x0, y0, yaw0), expressed in the origin's frame (what odometry started
    at the episode's first step reports). Other DoF unchanged."""
    m = np.array(motor, dtype=np.float64, copy=True)
    x0, y0, th0 = (float(v) for v in origin)
    fwd, left = into_frame(th0, m[..., BASE_X] - x0, m[..., BASE_Y] - y0)
    m[..., BASE_X], m[..., BASE_Y], m[..., BASE_YAW] = fwd, left, m[..., BASE_YAW] - th0
    return m


def from_start_frame(motor: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """The inverse of `to_start_frame`."""
    m = np.array(motor, dtype=np.float64, copy=True)
    x0, y0, th0 = (float(v) for v in origin)
    c, s = np.cos(th0), np.sin(th0)
    xr, yr = m[..., BASE_X].copy(), m[..., BASE_Y].copy()
    m[..., BASE_X], m[..., BASE_Y], m[..., BASE_YAW] = x0 + c * xr - s * yr, y0 + s * xr + c * yr, m[..., BASE_YAW] + th0
    return m


# ---------------------------------------------------------------------- the base as a velocity
#: How a model sees the base's x, y, yaw: "pose" (in the frame `base_frame` says) or "velocity" (the
#: per-step displacement in the previous pose's own frame [m, m, rad per control step]: what a base
#: commanded by velocity does in one period). The lift (index 12) stays a position either way.
BASE_REPRS = ("pose", "velocity")


def base_step(prev: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(..., 3) poses (x, y, yaw) → (..., 3) the displacement from `prev` to `pose` in `prev`'s own frame
    (dx forward, dy left, dyaw wrapped to [−π, π)): the same in every world or odometry frame."""
    prev, pose = np.asarray(prev, np.float64), np.asarray(pose, np.float64)
    fwd, left = into_frame(prev[..., 2], pose[..., 0] - prev[..., 0], pose[..., 1] - prev[..., 1])
    dyaw = (pose[..., 2] - prev[..., 2] + np.pi) % (2 * np.pi) - np.pi
    return np.stack([fwd, left, dyaw], axis=-1)


def apply_base_step(pose: np.ndarray, step: np.ndarray) -> np.ndarray:
    """The inverse of `base_step`: the pose reached from `pose` by the displacement `step` (its own frame)."""
    pose, step = np.asarray(pose, np.float64), np.asarray(step, np.float64)
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    return np.stack([pose[..., 0] + c * step[..., 0] - s * step[..., 1],
                     pose[..., 1] + s * step[..., 0] + c * step[..., 1], pose[..., 2] + step[..., 2]], axis=-1)


class BaseCodec:
    """The one place the base pose is turned into what a model sees, and a prediction back into a target.

        codec = BaseCodec(frame="start", repr="velocity")
        codec.reset()                       # at every episode start
        m = codec.encode(obs.motor)         # (13,) world frame → the model's frame/representation
        target = codec.decode(prediction)   # (13,) the model's → world-frame target

    frame "start": the pose relative to the episode's first observation (odometry); "world": as
    reported. repr "velocity": x, y, yaw replaced by the displacement since the previous observation
    (`base_step`; zero at the first), and a predicted displacement is applied to the latest observed
    pose (`apply_base_step`): the base drives until the model stops predicting motion, never to a
    pose counted from the start. Training (`encode_sequence`) runs the same code over recorded
    episodes, so the online and offline views cannot drift apart. Other DoF pass through."""

    def __init__(self, frame: str = "world", repr: str = "pose") -> None:
        if frame not in BASE_FRAMES:
            raise ValueError(f"base_frame {frame!r} not in {list(BASE_FRAMES)}")
        if repr not in BASE_REPRS:
            raise ValueError(f"base_repr {repr!r} not in {list(BASE_REPRS)}")
        self.frame, self.repr = frame, repr
        self.reset()

    def reset(self) -> None:
        self.origin: np.ndarray | None = None  # (3,) world pose at the first observation
        self.pose: np.ndarray | None = None    # (3,) world pose at the latest observation

    @property
    def identity(self) -> bool:
        return self.frame == "world" and self.repr == "pose"

    def encode(self, motor: np.ndarray) -> np.ndarray:
        """(13,) observed motor vector, world frame → the model's view (float64)."""
        m = np.array(motor, dtype=np.float64, copy=True)
        pose = m[BASE_X:BASE_YAW + 1].copy()
        if self.origin is None:
            self.origin = pose.copy()
        prev = pose if self.pose is None else self.pose
        self.pose = pose
        if self.repr == "velocity":
            m[BASE_X:BASE_YAW + 1] = base_step(prev, pose)
        elif self.frame == "start":
            m = to_start_frame(m, self.origin)
        return m

    def decode(self, prediction: np.ndarray) -> np.ndarray:
        """(13,) the model's prediction → (13,) world-frame target (after at least one `encode`)."""
        if self.identity:
            return np.array(prediction, dtype=np.float64, copy=True)
        if self.pose is None:
            raise RuntimeError("BaseCodec.decode before any encode: the base pose is unknown")
        t = np.array(prediction, dtype=np.float64, copy=True)
        if self.repr == "velocity":
            t[BASE_X:BASE_YAW + 1] = apply_base_step(self.pose, t[BASE_X:BASE_YAW + 1])
        elif self.frame == "start":
            t = from_start_frame(t, self.origin)
        return t

    def encode_sequence(self, motors: np.ndarray) -> np.ndarray:
        """(T, 13) a recorded episode's observed motor vectors → (T, 13) as the model sees them online."""
        self.reset()
        out = np.stack([self.encode(m) for m in np.asarray(motors)]) if len(motors) else np.asarray(motors, np.float64)
        self.reset()
        return out

    def encode_targets(self, motors: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """(T, 13) a recorded episode's observed states R_t and (T, 13) world-frame targets, row t the one
        the output made at step t − 1 is trained towards (row 0 is never a target) → (T, 13) those targets
        as the model must predict them: the values `decode`, right after `encode(R_{t−1})`, turns back into
        row t exactly. As a pose: the target in `frame`. As a velocity: the displacement from the pose
        observed at t − 1 to the target's pose (row 0: zero), so a commanded pose ahead of where the base
        was is reproduced online, not the step between two commands."""
        motors, targets = np.asarray(motors, np.float64), np.asarray(targets, np.float64)
        if motors.shape != targets.shape or motors.ndim != 2:
            raise ValueError(f"states {motors.shape} and targets {targets.shape} must both be (T, 13)")
        pose = slice(BASE_X, BASE_YAW + 1)
        if not len(motors) or self.identity:
            return targets.copy()
        if self.repr == "pose":                  # frame "start": the origin is the first observed state, as online
            return to_start_frame(targets, motors[0, pose])
        out = targets.copy()
        out[0, pose] = 0.0
        out[1:, pose] = base_step(motors[:-1, pose], targets[1:, pose])
        return out


def base_twist(pose: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """(3,) base pose (x, y, yaw) and its rate (ẋ, ẏ, yaẇ) in the odometry (or world) frame → (3,) the twist
    a velocity-commanded base takes: vx forward and vy left in the robot's own frame [m/s], wz [rad/s]."""
    vx, vy = into_frame(float(pose[2]), float(velocity[0]), float(velocity[1]))
    return np.array([vx, vy, velocity[2]], np.float64)


def integrate_base_steps(first: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """(3,) the first pose and (T, 3) per-step displacements (step 0 ignored, as `encode` makes it zero)
    → (T, 3) the poses they reach: the inverse of a velocity episode, for checks and plots."""
    poses = [np.asarray(first, np.float64)]
    for s in np.asarray(steps, np.float64)[1:]:
        poses.append(apply_base_step(poses[-1], s))
    return np.stack(poses)
