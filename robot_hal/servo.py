"""Jerk-limited servo between 10 Hz targets and the actuators: ruckig online trajectory generation.

    servo = RuckigServo(spec, servo_rate_hz=240.0, control_period=0.1)   # ticks_per_period == 24
    servo.reset(q0)                        # at rest at q0 (D,)
    every control period:
        servo.set_target(res.applied)      # a safety-checked target (robot_hal.safety)
        for _ in range(servo.ticks_per_period):
            sp = servo.step()              # Setpoint: position, velocity, acceleration, each (D,)
            send sp to the actuators

Shapes: (D,) float64 in motor-vector order (robot_hal.interface), D = len(spec.joints) = 13; units of
each DoF (rad or m; per s, s², s³). One `step` advances 1/servo_rate_hz seconds of trajectory time.

Planning (ruckig, position interface):
  * target position = the new target; target velocity = the feed-forward finite difference
    (target - previous target) / control_period, clipped to ±max_velocity and reduced near a joint
    limit so that coasting one more period and braking would stay inside [lower, upper], and to
    the speed a jerk-limited speed-up from the current speed reaches within the distance to the
    target (`ramp_distance`) — a faster one makes ruckig back away to gain run-up; zero for the
    first target after `reset` or after a watchdog stop. Target acceleration = 0.
  * minimum_duration = control_period with DurationDiscretization.Discrete: a target is reached
    in about one control period (later when the velocity/acceleration/jerk limits need longer).
  * The DoF are planned in independent, internally time-synchronized groups (SYNC_GROUPS: arm
    j1..j7, fingers, base x/y/yaw, torso), one ruckig instance each. Synchronizing all 13 DoF
    would stretch every motion to the slowest DoF's duration: a base or torso move would make the
    arm lag its targets (measured with the test spec, arm on a 0.3 Hz sine while the base ramps:
    arm error < 1e-6 rad grouped, 0.08 rad with all 13 DoF synchronized).
  * max_velocity / max_acceleration / max_jerk come from the spec; every setpoint satisfies them.
    The ruckig community version ignores max_position, so positions are clipped to [lower, upper].

Watchdog: when no new target arrived for two control periods (2 * ticks_per_period steps) — i.e.
two missed periods after the last target's own period — the servo brakes every DoF to rest as fast
as its limits allow (ruckig velocity interface, target velocity 0), then holds that position with
`stopped = True` until the next `set_target`. `stop()` triggers the same brake at once.
After `reset` the servo is also at rest and holding (`stopped = True`).

Errors: invalid limits raise ValueError naming the DoF at construction. ruckig 0.19.4 fails
numerically on some exact boundary inputs (a rest-to-rest move of exactly 2·a³/j², where the
acceleration limit is just reached — which a max-step move from rest hits whenever
v·T = 2·a³/j²); such a plan is retried with that group's jerk limit lowered by 1e-9 (then 1e-6,
1e-3) relative — still within the limits — until its next target; counted in `retries`. The same
retry covers result codes the binding cannot name (-101, ErrorTrajectoryDuration, surfaces as a
ValueError from pybind11). A failure that persists raises ServoError with ruckig's message and the
DoF's name.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
import ruckig

from robot_hal.interface import MOTOR_DOF, RobotSpec

#: Independent synchronization groups of the 13-D motor vector: arm j1..j7, fingers, base, torso.
SYNC_GROUPS: tuple[tuple[int, ...], ...] = (tuple(range(0, 7)), (7, 8), (9, 10, 11), (12,))
_OK = (ruckig.Result.Working, ruckig.Result.Finished)
# ruckig 0.19.4's Python binding raises RuckigError for most failures, but a result code missing from
# its Result enum (e.g. -101, ErrorTrajectoryDuration) escapes as pybind11's ValueError from the cast.
_RUCKIG_FAILURES = (ruckig.RuckigError, ValueError)
_JERK_NUDGES = (1e-9, 1e-6, 1e-3)  # relative jerk-limit reductions tried when ruckig fails numerically
_DOF_RE = re.compile(r"dof:? (\d+)", re.IGNORECASE)


class ServoError(RuntimeError):
    """The trajectory generator rejected its input or failed; the message names the DoF where known."""


@dataclass
class Setpoint:
    """One servo tick: position [rad|m], velocity [/s], acceleration [/s²]; each (D,) float64, owned."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


class _Group:
    """One ruckig instance over a subset `idx` of the DoF, with reused input/output objects."""

    def __init__(self, idx: tuple[int, ...], vmax, amax, jmax, dt: float, period: float) -> None:
        n = len(idx)
        self.idx = np.array(idx, dtype=np.intp)
        contiguous = list(idx) == list(range(idx[0], idx[0] + n))
        self.sl = slice(idx[0], idx[0] + n) if contiguous else self.idx  # slices assign faster per tick
        self.jmax = jmax[self.idx]
        self.otg = ruckig.Ruckig(n, dt)
        self.inp = ruckig.InputParameter(n)
        self.out = ruckig.OutputParameter(n)
        self.inp.max_velocity = vmax[self.idx].tolist()
        self.inp.max_acceleration = amax[self.idx].tolist()
        self.inp.max_jerk = self.jmax.tolist()
        self.zeros = [0.0] * n
        self.period = period
        self.jerk_nudged = False
        self.retries = 0
        self.stopping = False
        self.finished = True  # this group's brake is done (only meaningful while stopping)
        self.position_mode()

    def position_mode(self) -> None:
        inp = self.inp
        inp.control_interface = ruckig.ControlInterface.Position
        inp.synchronization = ruckig.Synchronization.Time
        inp.duration_discretization = ruckig.DurationDiscretization.Discrete
        inp.minimum_duration = self.period
        inp.target_acceleration = self.zeros

    def brake_mode(self) -> None:
        inp = self.inp
        inp.control_interface = ruckig.ControlInterface.Velocity
        inp.synchronization = ruckig.Synchronization.No  # each DoF brakes as fast as its own limits allow
        inp.duration_discretization = ruckig.DurationDiscretization.Continuous
        inp.minimum_duration = None
        inp.target_velocity = self.zeros
        inp.target_acceleration = self.zeros

    def at_rest(self, pos: list[float]) -> None:
        inp = self.inp
        inp.current_position = pos
        inp.current_velocity = self.zeros
        inp.current_acceleration = self.zeros
        inp.target_position = pos
        inp.target_velocity = self.zeros

    def restore_jerk(self) -> None:
        if self.jerk_nudged:
            self.inp.max_jerk = self.jmax.tolist()
            self.jerk_nudged = False

    def update(self) -> "ruckig.Result":
        try:
            return self.otg.update(self.inp, self.out)
        except _RUCKIG_FAILURES as first:
            for eps in _JERK_NUDGES:
                self.inp.max_jerk = (self.jmax * (1.0 - eps)).tolist()
                self.jerk_nudged = True
                try:
                    result = self.otg.update(self.inp, self.out)
                except _RUCKIG_FAILURES:
                    continue
                self.retries += 1
                return result
            if isinstance(first, ValueError):  # a result code the binding has no name for
                raise ruckig.RuckigError(f"ruckig failed with an unnamed result ({first}; -101 is "
                                         "ErrorTrajectoryDuration in ruckig's C++ sources)") from first
            raise first


class RuckigServo:
    """Online jerk-limited trajectory generator over all DoF of `spec`. Not thread-safe: one caller."""

    def __init__(self, spec: RobotSpec, servo_rate_hz: float, control_period: float) -> None:
        if not (np.isfinite(servo_rate_hz) and servo_rate_hz > 0):
            raise ValueError(f"servo_rate_hz must be > 0, got {servo_rate_hz!r}")
        if not (np.isfinite(control_period) and control_period > 0):
            raise ValueError(f"control_period must be > 0 s, got {control_period!r}")
        ticks_f = servo_rate_hz * control_period
        ticks = int(round(ticks_f))
        if ticks < 1 or abs(ticks - ticks_f) > 1e-6 * ticks_f:
            raise ValueError(
                f"servo_rate_hz * control_period must be a whole number of ticks >= 1, got "
                f"{servo_rate_hz} Hz * {control_period} s = {ticks_f:.6g}"
            )
        self.spec = spec
        self.names = spec.names
        self.dofs = len(spec.joints)
        self.servo_period = 1.0 / float(servo_rate_hz)
        self.control_period = float(control_period)
        self.ticks_per_period = ticks
        self._lower, self._upper = spec.lower, spec.upper
        self._vmax, self._amax, self._jmax = spec.max_velocity, spec.max_acceleration, spec.max_jerk
        _validate_limits(self)
        groups = SYNC_GROUPS if self.dofs == MOTOR_DOF else (tuple(range(self.dofs)),)
        self._groups = [_Group(g, self._vmax, self._amax, self._jmax, self.servo_period, self.control_period) for g in groups]
        self._zeros = np.zeros(self.dofs)
        self._pos = np.zeros(self.dofs)  # reused per-tick assembly buffers (copied into each Setpoint)
        self._vel = np.zeros(self.dofs)
        self._acc = np.zeros(self.dofs)
        self._watchdog_ticks = 2 * ticks
        self._ticks_since_target = 0
        self._prev_target: np.ndarray | None = None
        self._hold: np.ndarray | None = None  # position held while stopped; None while moving
        self._stopping = False
        self._ready = False
        self.stopped = True

    # ------------------------------------------------------------------ public API
    @property
    def retries(self) -> int:
        """Plans that needed a nudged jerk limit (see the module docstring)."""
        return sum(g.retries for g in self._groups)

    @property
    def ticks_since_target(self) -> int:
        """Servo ticks since the last set_target (the watchdog fires at 2 * ticks_per_period)."""
        return self._ticks_since_target

    def reset(self, position: np.ndarray) -> None:
        """Forget all motion: at rest at `position` (D,) (clipped into the joint range), holding."""
        pos = self._check(position, "reset position")
        np.clip(pos, self._lower, self._upper, out=pos)
        for g in self._groups:
            g.otg.reset()
            g.restore_jerk()
            g.position_mode()
            g.stopping = False
            g.at_rest(pos[g.idx].tolist())
        self._hold = pos
        self._prev_target = None
        self._ticks_since_target = 0
        self._stopping = False
        self._ready = True
        self.stopped = True

    def set_target(self, target: np.ndarray) -> None:
        """Plan toward a new (already safety-checked) target (D,); call at most once per control period."""
        if not self._ready:
            raise ServoError("RuckigServo.set_target called before reset(position)")
        tgt = self._check(target, "target")
        np.clip(tgt, self._lower, self._upper, out=tgt)
        if self._prev_target is None:
            vel = self._zeros
        else:
            vel = np.clip((tgt - self._prev_target) / self.control_period, -self._vmax, self._vmax)
            # Near a limit, allow only the speed from which one more period of coasting (the watchdog's
            # grace) plus a jerk-limited brake ends inside the range.
            vel = np.minimum(vel, self._safe_speed(self._upper - tgt))
            vel = np.maximum(vel, -self._safe_speed(tgt - self._lower))
            vel = self._reachable(tgt, vel)
        for g in self._groups:
            if self._hold is not None or g.stopping:
                g.position_mode()
                g.stopping = False
            g.restore_jerk()
            g.inp.target_position = tgt[g.idx].tolist()
            g.inp.target_velocity = vel[g.idx].tolist()
        self._hold = None
        self._stopping = False
        self.stopped = False
        self._prev_target = tgt
        self._ticks_since_target = 0

    def stop(self) -> None:
        """Brake to rest now (what the watchdog does after two missed periods), then hold."""
        if not self._ready or self._hold is not None or self._stopping:
            return
        for g in self._groups:
            g.restore_jerk()
            g.brake_mode()
            g.stopping = True
            g.finished = False
        self._stopping = True
        self._prev_target = None

    def step(self) -> Setpoint:
        """Advance one servo tick (1/servo_rate_hz s) and return the new setpoint."""
        if not self._ready:
            raise ServoError("RuckigServo.step called before reset(position)")
        if self._hold is not None:
            return Setpoint(self._hold.copy(), self._zeros.copy(), self._zeros.copy())
        if self._ticks_since_target >= self._watchdog_ticks and not self._stopping:
            self.stop()
        pos, vel, acc = self._pos, self._vel, self._acc
        all_finished = True
        for g in self._groups:
            if g.stopping and g.finished:  # this group already braked to rest; others still braking
                pos[g.sl] = g.inp.current_position
                vel[g.sl] = 0.0
                acc[g.sl] = 0.0
                continue
            try:
                result = g.update()
            except ruckig.RuckigError as e:
                raise ServoError(self._explain(str(e).strip(), g)) from e
            if result not in _OK:
                raise ServoError(self._explain(f"ruckig returned {result.name}", g))
            out = g.out
            out.pass_to_input(g.inp)
            sl = g.sl
            pos[sl] = out.new_position
            vel[sl] = out.new_velocity
            acc[sl] = out.new_acceleration
            if g.stopping:
                if result == ruckig.Result.Finished:
                    g.finished = True
                    vel[sl] = 0.0
                    acc[sl] = 0.0
                else:
                    all_finished = False
        self._ticks_since_target += 1
        np.clip(pos, self._lower, self._upper, out=pos)
        sp = Setpoint(pos.copy(), vel.copy(), acc.copy())
        if self._stopping and all_finished:
            self._finish_stop(sp.position)
        return sp

    # ------------------------------------------------------------------ internals
    def _finish_stop(self, pos: np.ndarray) -> None:
        for g in self._groups:
            g.stopping = False
            g.position_mode()
            g.at_rest(pos[g.idx].tolist())
        self._stopping = False
        self._hold = pos.copy()
        self.stopped = True

    def _current(self) -> tuple[np.ndarray, np.ndarray]:
        """(position, velocity) (D,) of the servo's state now: the held pose at rest, else the plan's."""
        if self._hold is not None:
            return self._hold.copy(), self._zeros.copy()
        pos, vel = np.empty(self.dofs), np.empty(self.dofs)
        for g in self._groups:
            pos[g.sl] = g.inp.current_position
            vel[g.sl] = g.inp.current_velocity
        return pos, vel

    def _reachable(self, tgt: np.ndarray, vel: np.ndarray) -> np.ndarray:
        """`vel` (D,) with each DoF's feed-forward speed lowered to what a jerk-limited speed-up from the
        current speed reaches within the distance to `tgt` (see `ramp_distance`). A faster target
        velocity cannot be met moving forwards: ruckig would back away from the target to gain run-up
        (measured: a base told 0.3 m/s towards a target 1.5 cm ahead from rest first reversed 1.5 cm)."""
        pos, cur = self._current()
        d = tgt - pos
        sign = np.sign(d)
        want = vel * sign  # the speed asked for in the direction of the target (> 0: towards it)
        v0 = np.maximum(cur * sign, 0.0)  # moving away is counted as at rest: conservative
        a, j = self._amax, self._jmax
        dist = np.abs(d)
        over = (want > v0) & (ramp_distance(v0, want, a, j) > dist)
        if not over.any():
            return vel
        lo, hi = v0[over].copy(), want[over].copy()
        ao, jo, do, vo = a[over], j[over], dist[over], v0[over]
        for _ in range(48):  # bisection: ramp_distance is increasing in the final speed
            mid = 0.5 * (lo + hi)
            fits = ramp_distance(vo, mid, ao, jo) <= do
            lo = np.where(fits, mid, lo)
            hi = np.where(fits, hi, mid)
        out = vel.copy()
        out[over] = lo * sign[over]
        return out

    def _safe_speed(self, distance: np.ndarray) -> np.ndarray:
        """Largest speed v with v*T + brake(v) <= distance, brake(v) = v²/(2a) + v·a/(2j) (>= the
        exact jerk-limited braking distance from (v, 0) for every v)."""
        a, j, T = self._amax, self._jmax, self.control_period
        b = a / (2.0 * j) + T
        d = np.maximum(distance, 0.0)
        return a * (np.sqrt(b * b + 2.0 * d / a) - b)

    def _check(self, x: np.ndarray, what: str) -> np.ndarray:
        a = np.array(x, dtype=np.float64)
        if a.shape != (self.dofs,):
            raise ValueError(f"{what} must have shape ({self.dofs},), got {a.shape}")
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise ServoError(f"{what} is non-finite at " + ", ".join(self._label(int(i)) for i in bad))
        return a

    def _label(self, i: int) -> str:
        return f"DoF {i} ({self.names[i]})" if 0 <= i < self.dofs else f"DoF {i}"

    def _explain(self, message: str, group: _Group) -> str:
        m = _DOF_RE.search(message)
        where = ""
        if m and int(m.group(1)) < len(group.idx):
            where = f" at {self._label(int(group.idx[int(m.group(1))]))}"
        inp = group.inp
        names = [self.names[i] for i in group.idx]
        return (
            f"servo trajectory generation failed{where}: {message} "
            f"(group {names}; current position {np.round(inp.current_position, 6).tolist()}, "
            f"target position {np.round(inp.target_position, 6).tolist()})"
        )


def ramp_distance(v0: np.ndarray, v: np.ndarray, a: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Distance covered speeding up from v0 to v >= v0 >= 0 as fast as acceleration a and jerk j
    allow, starting and ending at zero acceleration (elementwise, exact): the acceleration ramps
    up and down in a triangle when v - v0 < a²/j, else a trapezoid capped at a."""
    dv = np.maximum(v - v0, 0.0)
    trapezoid = dv >= a * a / j
    t = np.where(trapezoid, dv / a + a / j, 2.0 * np.sqrt(dv / j))  # symmetric profile: mean speed (v0+v)/2
    return 0.5 * (v0 + v) * t


def _validate_limits(servo: RuckigServo) -> None:
    for key, arr in (("max_velocity", servo._vmax), ("max_acceleration", servo._amax), ("max_jerk", servo._jmax)):
        for i in np.flatnonzero(~(np.isfinite(arr) & (arr > 0))):
            raise ValueError(f"{key} of {servo._label(int(i))} must be a positive finite number, got {arr[i]}")
    for i in np.flatnonzero(~(np.isfinite(servo._lower) & np.isfinite(servo._upper) & (servo._lower <= servo._upper))):
        raise ValueError(
            f"joint range of {servo._label(int(i))} must be finite with lower <= upper, "
            f"got [{servo._lower[i]}, {servo._upper[i]}]"
        )
