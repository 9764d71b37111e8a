"""One control loop for every policy on every robot. Knows nothing of tasks or models.

    log = run_episode(robot, policy, steps=150)              # twin: synchronous, as fast as it runs
    log = run_episode(robot, policy, steps=150, realtime=True)   # hardware: paced to the control period
    log.motor        # (T, D) observed motor vectors R_t, T = steps, D = 13
    log.applied      # (T, D) the targets the robot was actually sent
    log.n_refused, log.n_clipped, log.latency_summary(), log.base_distance, log.arm_distance

Per period t = 0..T-1 (obs_0 comes from robot.reset(home)):

    action_t = policy.step(obs_t)            # timed with perf_counter -> StepRecord.latency_s
    res_t    = robot.command(action_t.target)
    on_step(t, obs_t, action_t, res_t)       # e.g. write an episode file, draw attention points
    [realtime: sleep until the period ends on the monotonic clock; record an overrun if late]
    obs_{t+1} = robot.observe()

A policy that raises (KeyboardInterrupt included) gets `robot.command(None)` sent — no new target,
so the servo watchdog brings the robot to rest — and then the error propagates unchanged.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from robot_hal.clock import SYSTEM_CLOCK, Clock
from robot_hal.interface import ARM, BASE_X, BASE_Y, MOTOR_DOF, CommandResult, Observation, RobotInterface


@dataclass
class PolicyAction:
    """target: (D,) next motor target, or None for "no new target this period".
    info: anything the policy wants logged beside it (attention points, stage, ...)."""

    target: np.ndarray | None
    info: dict = field(default_factory=dict)


class Policy(Protocol):
    """reset() at each episode's start; step(obs) once per period. A policy that was trained at one
    control rate says so with an attribute `control_rate_hz` (float); run_episode then refuses a robot
    running at another rate (check_control_rate)."""

    def reset(self) -> None: ...

    def step(self, obs: Observation) -> PolicyAction: ...


class ControlRateMismatch(ValueError):
    """A policy trained at one control rate was given a robot running at another."""


def check_control_rate(robot: RobotInterface, policy) -> None:
    """ControlRateMismatch when the policy records a control rate other than the robot's (1 / control_period)."""
    want = getattr(policy, "control_rate_hz", None)
    if want is None:
        return
    have = 1.0 / float(robot.control_period)
    if abs(have - float(want)) > 1e-6 * max(have, float(want)):
        note = getattr(policy, "control_rate_note", None)
        raise ControlRateMismatch(f"the policy was trained at {float(want):g} Hz but the robot runs at {have:g} Hz "
                         f"(control_period {robot.control_period:g} s): its motion per step would be wrong; "
                         f"run the robot at {float(want):g} Hz or train at {have:g} Hz" + (f" ({note})" if note else ""))


@dataclass
class StepRecord:
    """What happened in period t. Arrays (D,) are owned copies.

    timestamp: obs_t.timestamp [s]; motor: obs_t.motor; target: what the policy asked for;
    applied/refused/clipped/reasons: the robot's CommandResult; latency_s: policy.step wall time;
    overrun_s: realtime only — how far past the period's end the loop body ran (0 when on time).
    """

    t: int
    timestamp: float
    motor: np.ndarray
    target: np.ndarray | None
    applied: np.ndarray
    refused: bool
    clipped: np.ndarray
    reasons: list[str]
    latency_s: float
    overrun_s: float = 0.0


@dataclass
class EpisodeLog:
    """The steps of one episode plus the motor vector observed after the last one (final_motor)."""

    steps: list[StepRecord]
    final_motor: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.steps)

    @property
    def motor(self) -> np.ndarray:
        """(T, D) observed motor vectors, one per step (before its command)."""
        return _stack([s.motor for s in self.steps])

    @property
    def applied(self) -> np.ndarray:
        """(T, D) targets actually sent."""
        return _stack([s.applied for s in self.steps])

    @property
    def latency(self) -> np.ndarray:
        """(T,) policy step times [s]."""
        return np.array([s.latency_s for s in self.steps], dtype=np.float64)

    @property
    def n_refused(self) -> int:
        return sum(1 for s in self.steps if s.refused)

    @property
    def n_clipped(self) -> int:
        """Number of steps in which at least one DoF was clipped."""
        return sum(1 for s in self.steps if bool(np.any(s.clipped)))

    @property
    def n_overruns(self) -> int:
        return sum(1 for s in self.steps if s.overrun_s > 0.0)

    def latency_summary(self) -> dict[str, float]:
        """Policy latency [s]: mean, median, p95, max (zeros for an empty log)."""
        lat = self.latency
        if lat.size == 0:
            return {"mean": 0.0, "median": 0.0, "p95": 0.0, "max": 0.0}
        return {
            "mean": float(lat.mean()),
            "median": float(np.median(lat)),
            "p95": float(np.percentile(lat, 95)),
            "max": float(lat.max()),
        }

    def _trajectory(self) -> np.ndarray:
        m = self.motor
        if self.final_motor is not None:
            m = np.vstack([m, self.final_motor[None, :]])
        return m

    @property
    def base_distance(self) -> float:
        """Distance the base travelled in the plane [m]: sum of |Δ(x, y)| over observed periods."""
        m = self._trajectory()
        if len(m) < 2:
            return 0.0
        return float(np.linalg.norm(np.diff(m[:, BASE_X:BASE_Y + 1], axis=0), axis=1).sum())

    @property
    def arm_distance(self) -> float:
        """Summed absolute motion of the arm joints j1..j7 [rad]: sum over periods and joints of |Δq|."""
        m = self._trajectory()
        if len(m) < 2:
            return 0.0
        return float(np.abs(np.diff(m[:, ARM], axis=0)).sum())


def _stack(rows: list[np.ndarray]) -> np.ndarray:
    if not rows:
        return np.zeros((0, MOTOR_DOF), dtype=np.float64)
    return np.stack(rows).astype(np.float64, copy=False)


OnStep = Callable[[int, Observation, PolicyAction, CommandResult], None]


def run_episode(
    robot: RobotInterface,
    policy: Policy,
    steps: int,
    *,
    home: np.ndarray | None = None,
    on_step: OnStep | None = None,
    realtime: bool = False,
    clock: Clock = SYSTEM_CLOCK,
) -> EpisodeLog:
    """Run `steps` control periods of `policy` on `robot`; see the module docstring for the order.
    `clock` (robot_hal.clock): what latencies, deadlines and sleeps use (tests pass a manual one)."""
    if steps < 0:
        raise ValueError(f"steps must be >= 0, got {steps}")
    check_control_rate(robot, policy)
    period = float(robot.control_period)
    obs = robot.reset(home)
    policy.reset()
    records: list[StepRecord] = []
    deadline = clock.monotonic() + period
    for t in range(steps):
        t0 = clock.perf_counter()
        try:
            action = policy.step(obs)
        except BaseException:
            robot.command(None)  # no new target: the servo watchdog stops the robot
            raise
        latency = clock.perf_counter() - t0
        res = robot.command(action.target)
        if on_step is not None:
            on_step(t, obs, action, res)
        overrun = 0.0
        if realtime:
            now = clock.monotonic()
            if now < deadline:
                clock.sleep(deadline - now)
                deadline += period
            else:
                overrun = now - deadline
                deadline = now + period  # re-anchor: never burst commands to catch up
        records.append(
            StepRecord(
                t=t,
                timestamp=float(obs.timestamp),
                motor=obs.motor,
                target=None if action.target is None else np.array(action.target, dtype=np.float64),
                applied=np.array(res.applied, dtype=np.float64),
                refused=bool(res.refused),
                clipped=np.array(res.clipped, dtype=bool),
                reasons=list(res.reasons),
                latency_s=latency,
                overrun_s=overrun,
            )
        )
        obs = robot.observe()
    return EpisodeLog(steps=records, final_motor=obs.motor)
