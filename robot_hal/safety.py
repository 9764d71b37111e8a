"""Command safety: refuse non-finite targets, clip to joint limits, clip the per-period step. Pure functions.

Every backend passes each requested 13-D target through `apply_safety` before it reaches the servo
(`robot_hal.servo.RuckigServo`), so the twin and the hardware refuse and clip identically.

    limits = limits_from_spec(spec, control_period=0.1)     # max_step = max_velocity * control_period
    res = apply_safety(target, previous, limits)            # -> robot_hal.interface.CommandResult
    servo.set_target(res.applied)                           # (or hold `previous` when res.refused)

Shapes: every array is (D,) float64, D = 13 in motor-vector order (robot_hal.interface); units are the
DoF's own (rad or m; max_step in rad or m per control period).

Rules, in this order:
  1. target None        -> no new target this period: applied = previous (a copy), requested = None.
  2. wrong shape        -> ValueError naming the expected and the given shape (a programming error).
  3. any NaN / ±Inf     -> refused: applied = previous, one reason naming every offending DoF.
  4. outside [lower, upper] -> clipped into the range; one reason per DoF with value and limit.
  5. |applied - previous| > max_step -> clipped to previous ± max_step; one reason per DoF.
     The step limit is applied last and wins: when `previous` itself lies outside the joint range
     (a measured state slightly past a limit) the target moves back toward the range by at most
     max_step per period rather than jumping.
`clipped` flags every DoF changed by rule 4 or 5.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from robot_hal.interface import CommandResult, RobotSpec


@dataclass(frozen=True)
class SafetyLimits:
    """Position range and per-control-period step limit of each DoF; arrays are (D,) float64, read-only.

    names: optional DoF names in the same order, used in the reasons ("DoF 3 (arm_j4)").
    """

    lower: np.ndarray
    upper: np.ndarray
    max_step: np.ndarray
    names: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        arrays = {}
        for key in ("lower", "upper", "max_step"):
            a = np.array(getattr(self, key), dtype=np.float64)
            if a.ndim != 1:
                raise ValueError(f"SafetyLimits.{key} must be 1-D (D,), got shape {a.shape}")
            a.setflags(write=False)
            arrays[key] = a
        d = arrays["lower"].shape[0]
        for key, a in arrays.items():
            if a.shape != (d,):
                raise ValueError(f"SafetyLimits.{key} has shape {a.shape}, expected ({d},) like lower")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"SafetyLimits.{key} has non-finite entries at DoF {np.flatnonzero(~np.isfinite(a)).tolist()}")
            object.__setattr__(self, key, a)
        bad = np.flatnonzero(arrays["lower"] > arrays["upper"])
        if bad.size:
            raise ValueError(f"SafetyLimits: lower > upper at DoF {bad.tolist()}")
        bad = np.flatnonzero(arrays["max_step"] <= 0.0)
        if bad.size:
            raise ValueError(f"SafetyLimits: max_step must be > 0, not at DoF {bad.tolist()}")
        if self.names and len(self.names) != d:
            raise ValueError(f"SafetyLimits.names has {len(self.names)} entries, expected {d}")
        object.__setattr__(self, "names", tuple(self.names))

    @property
    def dofs(self) -> int:
        return int(self.lower.shape[0])

    def label(self, i: int) -> str:
        """'DoF 3 (arm_j4)' or 'DoF 3' when no names are known."""
        return f"DoF {i} ({self.names[i]})" if self.names else f"DoF {i}"


def limits_from_spec(spec: RobotSpec, control_period: float) -> SafetyLimits:
    """Joint range from the spec; max_step = max_velocity * control_period [s]."""
    if not (np.isfinite(control_period) and control_period > 0.0):
        raise ValueError(f"control_period must be a positive number of seconds, got {control_period!r}")
    return SafetyLimits(
        lower=spec.lower,
        upper=spec.upper,
        max_step=spec.max_velocity * float(control_period),
        names=spec.names,
    )


def apply_safety(target: np.ndarray | None, previous: np.ndarray, limits: SafetyLimits) -> CommandResult:
    """Check one requested target against `limits`, relative to the previously applied target `previous`.

    Returns a CommandResult whose arrays are fresh copies (never views of the inputs).
    """
    d = limits.dofs
    prev = np.array(previous, dtype=np.float64)
    if prev.shape != (d,):
        raise ValueError(f"previous target must have shape ({d},), got {prev.shape}")
    if not np.all(np.isfinite(prev)):
        raise ValueError(f"previous target must be finite; non-finite at DoF {np.flatnonzero(~np.isfinite(prev)).tolist()}")
    if target is None:
        return CommandResult(requested=None, applied=prev, clipped=np.zeros(d, dtype=bool))

    requested = np.array(target, dtype=np.float64)
    if requested.shape != (d,):
        raise ValueError(f"target must have shape ({d},) (motor order, robot_hal.interface), got {requested.shape}")

    bad = np.flatnonzero(~np.isfinite(requested))
    if bad.size:
        where = ", ".join(f"{limits.label(int(i))}={requested[i]}" for i in bad)
        return CommandResult(
            requested=requested,
            applied=prev,
            refused=True,
            clipped=np.zeros(d, dtype=bool),
            reasons=[f"refused: non-finite target at {where}; holding the previous target"],
        )

    reasons: list[str] = []
    applied = np.clip(requested, limits.lower, limits.upper)
    range_clipped = applied != requested
    for i in np.flatnonzero(range_clipped):
        side, bound = ("above upper", limits.upper[i]) if requested[i] > limits.upper[i] else ("below lower", limits.lower[i])
        reasons.append(f"{limits.label(int(i))}: target {requested[i]:.6g} {side} limit {bound:.6g}; clipped")

    lo, hi = prev - limits.max_step, prev + limits.max_step
    stepped = np.clip(applied, lo, hi)
    step_clipped = stepped != applied
    for i in np.flatnonzero(step_clipped):
        reasons.append(
            f"{limits.label(int(i))}: step {applied[i] - prev[i]:+.6g} exceeds max step {limits.max_step[i]:.6g} "
            f"per period; clipped to {stepped[i]:.6g}"
        )
    return CommandResult(
        requested=requested,
        applied=stepped,
        refused=False,
        clipped=range_clipped | step_clipped,
        reasons=reasons,
    )
