"""The phases of a scripted expert and the Policy base they make up (`PhaseExpert`); the toolkit they
plan with (timing, poses, IK: `ExpertContext`) is sim/experts.py, whose docstring gives the conventions.

    JointMove / GripperMove / CartesianMove / Hold / WaitUntil      the phases; any `Phase` subclass works
    PacedMove(move, tempo)                 a JointMove at a demonstration's tempo (sim.tempo)
    CruiseMove(move, tempo)                the same goal, the base cruising at tempo.cruise_speed (sim.tempo)
    stretch_to_fit(ctx, q, n, path_of)     plan n steps, stretch n until no step passes the step limit
    top_down_grasp(candidates, ...)        drive → approach → descend → close → grip → lift, shared by tasks
"""
from __future__ import annotations

import abc
import math
from typing import Callable

import numpy as np

from robot_hal.interface import BASE_POSE, BASE_X, BASE_Y, BASE_YAW, FINGERS, MOTOR_DOF, Observation
from robot_hal.loop import PolicyAction
from sim.experts import (FINGER_OPEN, DEFAULT_SPEED, WAYPOINT_IK, WAYPOINT_REFINE, ExpertContext, joint_path,
                         min_jerk_fractions, steps_for, translated, with_base, with_fingers)


def stretch_to_fit(ctx: ExpertContext, q: np.ndarray, n: int,
                   path_of: Callable[[int], tuple[np.ndarray, int]], tries: int = 4) -> np.ndarray:
    """The plan of a move from `q`, stretched until it fits the step limit: `path_of(n)` plans n steps
    and returns (path (n, D), IK failures); while some step of the path moves a DoF by more than 90 %
    of its per-period limit, n grows so that step would be at 80 %, at most `tries` plans. The IK
    failures of the path actually used are added to ctx.ik_failures."""
    for _ in range(tries):
        path, failures = path_of(n)
        peak = np.max(np.abs(np.diff(np.vstack([q[None, :], path]), axis=0)) / ctx.max_step)
        if peak <= 0.9:
            break
        n = int(math.ceil(n * peak / 0.8))
    ctx.ik_failures += failures
    return path


class Phase(abc.ABC):
    """One stage of an expert. `start` is called once when the phase begins (plan here, from the state
    of that moment); `next` then returns one (13,) target per control step, or None when done."""

    def __init__(self, name: str) -> None:
        self.name = name

    @abc.abstractmethod
    def start(self, ctx: ExpertContext, q: np.ndarray) -> None: ...

    @abc.abstractmethod
    def next(self, ctx: ExpertContext, obs: Observation) -> np.ndarray | None: ...


class PlannedPhase(Phase):
    """A phase whose whole (T, 13) target sequence is planned in `start` (`plan` returns it)."""

    def start(self, ctx: ExpertContext, q: np.ndarray) -> None:
        path = np.asarray(self.plan(ctx, np.array(q, dtype=np.float64)), dtype=np.float64)
        if path.ndim != 2 or path.shape[1] != MOTOR_DOF:
            raise ValueError(f"phase {self.name!r} planned shape {path.shape}, expected (T, {MOTOR_DOF})")
        self._path = path
        self._k = 0

    @abc.abstractmethod
    def plan(self, ctx: ExpertContext, q: np.ndarray) -> np.ndarray: ...

    def next(self, ctx: ExpertContext, obs: Observation) -> np.ndarray | None:
        if self._k >= len(self._path):
            return None
        self._k += 1
        return self._path[self._k - 1]


class JointMove(PlannedPhase):
    """Min-jerk in joint space from q to `goal(ctx, q)` (13,), every DoF at most `speed` × max_velocity."""

    def __init__(self, name: str, goal: Callable[[ExpertContext, np.ndarray], np.ndarray],
                 speed: float = DEFAULT_SPEED, min_steps: int = 1) -> None:
        super().__init__(name)
        self.goal, self.speed, self.min_steps = goal, speed, min_steps

    def clipped_goal(self, ctx: ExpertContext, q: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(self.goal(ctx, q), dtype=np.float64), ctx.lower, ctx.upper)

    def plan(self, ctx: ExpertContext, q: np.ndarray) -> np.ndarray:
        g = self.clipped_goal(ctx, q)
        n = steps_for(g - q, ctx.step_rate(self.speed), self.min_steps)
        return joint_path(q, g, n)


class PacedMove(JointMove):
    """A JointMove at a sim.tempo.Tempo: `pause_before` steps at rest, the min-jerk move to the fraction
    `pause_at` of the way, `pause_during` steps at rest, the rest of the move — each segment at
    the move's speed × `speed_scale`. The same goal as the move it paces; with no pause one segment."""

    def __init__(self, move: JointMove, tempo) -> None:
        super().__init__(move.name, move.goal, move.speed * tempo.speed_scale, move.min_steps)
        self.tempo = tempo

    def plan(self, ctx: ExpertContext, q: np.ndarray) -> np.ndarray:
        g = self.clipped_goal(ctx, q)
        rate, tempo = ctx.step_rate(self.speed), self.tempo
        parts = [np.repeat(q[None, :], tempo.pause_before, axis=0)]
        if tempo.pause_during > 0:
            mid = q + tempo.pause_at * (g - q)
            parts += [joint_path(q, mid, steps_for(mid - q, rate, self.min_steps)),
                      np.repeat(mid[None, :], tempo.pause_during, axis=0),
                      joint_path(mid, g, steps_for(g - mid, rate, self.min_steps))]
        else:
            parts.append(joint_path(q, g, steps_for(g - q, rate, self.min_steps)))
        return np.concatenate(parts, axis=0)


def cruise_fractions(steps: int, ramp: int) -> np.ndarray:
    """(steps,) the fraction of a cruise done after each of `steps` control steps (the last = 1): the
    speed rises over `ramp` steps as sin², holds, and falls as it rose (a drive shorter than two ramps
    never reaches full speed). Every step moves forward; speed and acceleration are zero at rest."""
    if steps < 1 or ramp < 1:
        raise ValueError(f"cruise_fractions: steps and ramp must be >= 1, got {steps}, {ramp}")
    k = np.arange(steps, dtype=np.float64) + 0.5
    w = np.minimum(1.0, np.minimum(np.sin(0.5 * np.pi * np.minimum(k / ramp, 1.0)) ** 2,
                                   np.sin(0.5 * np.pi * np.minimum((steps - k) / ramp, 1.0)) ** 2))
    s = np.cumsum(w)
    return s / s[-1]


class CruiseMove(JointMove):
    """The drive `move` as a teleoperator drives (sim.tempo, "cruise"): the same goal; the base goes
    there in a straight line, accelerating over `ramp` steps to `tempo.cruise_speed` m/s, cruising,
    braking over `ramp` steps — so its duration grows with the distance — with `pause_before` steps at
    rest first and, if `pause_during`, a stop of that many steps after the fraction `pause_at` of the
    way (two cruises that meet at rest). Arm, fingers and lift make the move's min-jerk move to their
    goal (at the move's speed × `speed_scale`) timed by `tempo.reach`: ending as the base arrives
    ("arrive"; from a start near enough that the arm needs longer, both set off together) or
    starting as the robot sets off ("set_off"); each part holds once done. Yaw is counted in metres
    at the ratio of the two speed limits. `tempo.stop_offset` moves the base's stop along its way
    (x, y; the arm's goal stays the one planned for the drive's goal: the next phases plan from
    where the base stopped)."""

    def __init__(self, move: JointMove, tempo, ramp: int | None = None) -> None:
        from sim.tempo import CRUISE_RAMP_STEPS
        if not tempo.cruise:
            raise ValueError(f"CruiseMove needs a cruise tempo (cruise_speed > 0), got {tempo.to_dict()}")
        super().__init__(move.name, move.goal, move.speed * tempo.speed_scale, move.min_steps)
        self.tempo, self.ramp = tempo, int(CRUISE_RAMP_STEPS if ramp is None else ramp)

    def _cruise(self, ctx: ExpertContext, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(n, 3) base poses of one cruise from a to b (excluded, included); (0, 3) when a == b."""
        per_step = self.tempo.cruise_speed * float(ctx.dt)
        yaw_scale = float(ctx.max_step[BASE_X]) / max(float(ctx.max_step[BASE_YAW]), 1e-12)
        length = max(math.hypot(b[0] - a[0], b[1] - a[1]), abs(b[2] - a[2]) * yaw_scale)
        if length < 1e-9:
            return np.zeros((0, 3))
        n = int(math.ceil(length / per_step - 1e-9)) + self.ramp
        return a[None, :] + cruise_fractions(n, self.ramp)[:, None] * (b - a)[None, :]

    def plan(self, ctx: ExpertContext, q: np.ndarray) -> np.ndarray:
        g, tempo = self.clipped_goal(ctx, q), self.tempo
        a, b = q[BASE_POSE], g[BASE_POSE].copy()
        way = math.hypot(b[0] - a[0], b[1] - a[1])
        if tempo.stop_offset != 0 and way > 1e-6:
            b[:2] += tempo.stop_offset * (b[:2] - a[:2]) / way
            g = g.copy()
            g[BASE_POSE] = b
        if tempo.pause_during > 0:
            mid = a + tempo.pause_at * (b - a)
            first = self._cruise(ctx, a, mid)
            base = np.vstack([first, np.repeat((first[-1] if len(first) else a)[None, :], tempo.pause_during, axis=0),
                              self._cruise(ctx, mid, b)])
        else:
            base = self._cruise(ctx, a, b)
        rest = np.ones(MOTOR_DOF, dtype=bool)
        rest[BASE_POSE] = False
        arm = joint_path(q[rest], g[rest], steps_for(g[rest] - q[rest], ctx.step_rate(self.speed)[rest], self.min_steps))
        n = max(len(base), len(arm))
        path = np.repeat(g[None, :], tempo.pause_before + n, axis=0)
        path[:tempo.pause_before] = q
        body = path[tempo.pause_before:]
        body[:len(base), BASE_POSE] = base
        lead = n - len(arm) if tempo.reach == "arrive" else 0
        body[:lead][:, rest] = q[rest]
        body[lead:lead + len(arm)][:, rest] = arm
        return path


class GripperMove(JointMove):
    """Both fingers to `opening` [m] per finger (0 closed .. 0.04 open); everything else holds."""

    def __init__(self, name: str, opening: float, speed: float = 0.6, min_steps: int = 2) -> None:
        super().__init__(name, lambda ctx, q: with_fingers(q, opening), speed, min_steps)


class Hold(PlannedPhase):
    """Keep the current target for `steps` control steps."""

    def __init__(self, name: str, steps: int) -> None:
        super().__init__(name)
        self.steps = int(steps)

    def plan(self, ctx: ExpertContext, q: np.ndarray) -> np.ndarray:
        return np.repeat(q[None, :], self.steps, axis=0)


class WaitUntil(Phase):
    """Hold the current target until `condition(ctx)` is true (checked every step) or `max_steps` passed."""

    def __init__(self, name: str, condition: Callable[[ExpertContext], bool], max_steps: int) -> None:
        super().__init__(name)
        self.condition, self.max_steps = condition, int(max_steps)

    def start(self, ctx: ExpertContext, q: np.ndarray) -> None:
        self._q, self._k = np.array(q, dtype=np.float64), 0

    def next(self, ctx: ExpertContext, obs: Observation) -> np.ndarray | None:
        if self._k >= self.max_steps or self.condition(ctx):
            return None
        self._k += 1
        return self._q


class CartesianMove(PlannedPhase):
    """Straight-line TCP motion (world frame) from the TCP pose of q to `goal(ctx, q)` (4, 4), orientation
    slerped, min-jerk in time with peak TCP speed <= `speed` m/s and rotation <= `angular_speed` rad/s;
    IK at every waypoint warm-started from the previous one; base fixed at q's base. `fingers`, when
    given, moves the fingers to that opening over the same steps. If a joint would move faster than
    its step limit allows, the move is slowed down to fit."""

    def __init__(self, name: str, goal: Callable[[ExpertContext, np.ndarray], np.ndarray], speed: float = 0.15,
                 angular_speed: float = 0.8, fingers: float | None = None, min_steps: int = 2) -> None:
        super().__init__(name)
        self.goal, self.speed, self.angular_speed = goal, speed, angular_speed
        self.fingers, self.min_steps = fingers, min_steps

    def plan(self, ctx: ExpertContext, q: np.ndarray) -> np.ndarray:
        start = ctx.tcp_pose(q)
        goal = np.asarray(self.goal(ctx, q), dtype=np.float64)
        dist = float(np.linalg.norm(goal[:3, 3] - start[:3, 3]))
        axis_angle = _rotvec(goal[:3, :3] @ start[:3, :3].T)
        angle = float(np.linalg.norm(axis_angle))
        n = steps_for(np.array([dist, angle]), np.array([self.speed, self.angular_speed]) * ctx.dt, self.min_steps)
        return stretch_to_fit(ctx, q, n, lambda n: self._ik_path(ctx, q, start, goal, axis_angle, n))

    def _ik_path(self, ctx, q, start, goal, axis_angle, n) -> tuple[np.ndarray, int]:
        out = np.empty((n, MOTOR_DOF))
        cur = np.array(q, dtype=np.float64)
        f0 = float(q[FINGERS.start])
        failures = 0
        for k, s in enumerate(min_jerk_fractions(n)):
            t = np.eye(4)
            t[:3, 3] = start[:3, 3] + s * (goal[:3, 3] - start[:3, 3])
            t[:3, :3] = _rotmat(s * axis_angle) @ start[:3, :3]
            cur, ok = ctx.ik(t, cur, WAYPOINT_IK, refine=WAYPOINT_REFINE, refine_step=0.02)
            failures += 0 if ok else 1
            if self.fingers is not None:
                cur[FINGERS] = f0 + s * (self.fingers - f0)
            out[k] = cur
        return out, failures


def _rotvec(r: np.ndarray) -> np.ndarray:
    """Axis-angle vector (3,) of rotation matrix r."""
    cos = np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)
    angle = math.acos(cos)
    v = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    s = np.linalg.norm(v)
    if angle < 1e-9:
        return 0.5 * v
    if s < 1e-9:  # angle ~ pi
        b = (r + np.eye(3)) / 2.0
        k = int(np.argmax(np.diag(b)))
        axis = b[:, k] / math.sqrt(max(b[k, k], 1e-12))
        return angle * axis / np.linalg.norm(axis)
    return angle * v / s


def _rotmat(v: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of axis-angle vector v (Rodrigues)."""
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        return np.eye(3)
    k = v / angle
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx


# ---------------------------------------------------------------------- the policy
class PhaseExpert(abc.ABC):
    """A robot_hal.loop.Policy that runs `phases()` in order (see the module docstring).

    Subclasses implement `phases()`, called at every `reset()` (so closures read the world afresh).
    After the last phase the final target is held. `phase` names the phase that produced the latest
    target ("done" after the last one)."""

    def __init__(self, ctx: ExpertContext) -> None:
        self.ctx = ctx
        self.reset()

    @abc.abstractmethod
    def phases(self) -> list[Phase]: ...

    def set_tempo(self, tempo) -> None:
        """Drive at `tempo` (sim.tempo.Tempo) from the next reset on: the phase named "drive" (a JointMove)
        becomes a PacedMove (a CruiseMove for a cruise tempo); the fixed Tempo() leaves the expert as it is."""
        self.tempo = tempo
        self.reset()

    def reset(self) -> None:
        phases = list(self.phases())
        tempo = getattr(self, "tempo", None)
        if tempo is not None and not tempo.fixed:
            drives = [i for i, p in enumerate(phases) if p.name == "drive" and isinstance(p, JointMove)]
            if not drives:
                raise ValueError(f"{type(self).__name__}: no JointMove phase named 'drive' to pace")
            phases[drives[0]] = (CruiseMove if tempo.cruise else PacedMove)(phases[drives[0]], tempo)
        self._phases = phases
        self._index = -1
        self._q: np.ndarray | None = None
        self.phase = "start"
        self.ctx.ik_failures = 0

    def step(self, obs: Observation) -> PolicyAction:
        if self._q is None:
            self._q = obs.motor.copy()
        target = None
        while target is None:
            if 0 <= self._index < len(self._phases):
                target = self._phases[self._index].next(self.ctx, obs)
                if target is not None:
                    break
            self._index += 1
            if self._index >= len(self._phases):
                self._index = len(self._phases)
                self.phase = "done"
                target = self._q
                break
            self._phases[self._index].start(self.ctx, self._q)
            self.phase = self._phases[self._index].name
        self._q = np.array(target, dtype=np.float64)
        info = {"phase": self.phase, "phase_index": self._index, "ik_failures": self.ctx.ik_failures}
        return PolicyAction(target=self._q.copy(), info=info)


def top_down_grasp(candidates: Callable[[], list[np.ndarray]], work_x: float, close_to: float,
                   holding: Callable[[], bool], lift_dz: float, lift_speed: float) -> list[Phase]:
    """The top-down grasp of place_coffee and take_kettle as phases: drive (base to x = work_x at its
    lateral y, arm 12 cm above the best grasp, fingers open) → approach (5 cm above) → descend → close
    to `close_to` [m per finger] → wait until `holding()` (≤ 6 steps) → lift by `lift_dz` [m].
    `candidates()` gives the TCP poses (4, 4) that pinch the object, read from the world when planned."""

    def grasp_pose(ctx: ExpertContext, q: np.ndarray) -> np.ndarray:
        sol, _ = ctx.ik_best(candidates(), q)
        return ctx.tcp_pose(sol)

    def drive(ctx: ExpertContext, q: np.ndarray) -> np.ndarray:
        goal = with_fingers(with_base(q, (work_x, q[BASE_Y], 0.0)), FINGER_OPEN)
        return ctx.ik_pregrasp(candidates(), goal, dz=0.12)

    return [
        JointMove("drive", drive, speed=0.5),
        CartesianMove("approach", lambda ctx, q: translated(grasp_pose(ctx, q), dz=0.05), speed=0.2),
        CartesianMove("descend", grasp_pose, speed=0.1),
        GripperMove("close", close_to, speed=0.8),
        WaitUntil("grip", lambda ctx: holding(), max_steps=6),
        CartesianMove("lift", lambda ctx, q: translated(ctx.tcp_pose(q), dz=lift_dz), speed=lift_speed),
    ]
