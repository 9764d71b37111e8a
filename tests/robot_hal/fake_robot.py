"""Test-only robot backends and specs: `make_test_spec`, `TEST_HOME`, `FakeRobot`.

`make_test_spec()` is a hand-written 13-DoF `RobotSpec` (motor order of robot_hal.interface) with
limits of the size a mobile manipulator has, so the HAL tests do not depend on the URDF.

`FakeRobot` is an in-memory kinematic robot that tracks the servo perfectly: every control period
it runs the real safety + RuckigServo pipeline and the servo setpoint positions *become* the joint
state (velocities likewise). Images are synthesized deterministically from the state — a colour
gradient, a square whose place depends on the arm joints (shifted by a disparity in the right eye),
plus seeded noise keyed by (seed, period index) — so `observe()` is a pure function of the state.
"""
from __future__ import annotations

import numpy as np

from robot_hal.interface import (
    CommandResult,
    JointLimits,
    Observation,
    RobotInterface,
    RobotSpec,
)
from robot_hal.safety import apply_safety, limits_from_spec
from robot_hal.servo import RuckigServo

# name, lower, upper, max_velocity, max_acceleration, max_jerk, max_effort
_JOINTS = (
    ("arm_j1", -2.9, 2.9, 1.5, 6.0, 500.0, 80.0),
    ("arm_j2", -1.76, 1.76, 1.5, 6.0, 500.0, 80.0),
    ("arm_j3", -2.9, 2.9, 1.5, 6.0, 500.0, 80.0),
    ("arm_j4", -3.07, -0.07, 1.5, 6.0, 500.0, 80.0),
    ("arm_j5", -2.9, 2.9, 2.0, 8.0, 600.0, 12.0),
    ("arm_j6", -0.02, 3.75, 2.0, 8.0, 600.0, 12.0),
    ("arm_j7", -2.9, 2.9, 2.0, 8.0, 600.0, 12.0),
    ("finger_left", 0.0, 0.04, 0.1, 1.0, 20.0, 20.0),
    ("finger_right", 0.0, 0.04, 0.1, 1.0, 20.0, 20.0),
    ("base_x", -5.0, 5.0, 0.5, 1.0, 10.0, 200.0),
    ("base_y", -5.0, 5.0, 0.5, 1.0, 10.0, 200.0),
    ("base_yaw", -3.14, 3.14, 1.0, 2.0, 20.0, 100.0),
    # the torso sits on a ruckig 0.19.4 corner on purpose: v·T = 2·a³/j² = 0.01 m (see test_servo)
    ("torso_lift", 0.0, 0.4, 0.1, 0.5, 5.0, 500.0),
)

TEST_HOME = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8, 0.02, 0.02, 0.0, 0.0, 0.0, 0.2])


def make_test_spec() -> RobotSpec:
    """A 13-DoF spec by hand (stands in for robot_hal.urdf_spec.load_robot_spec in HAL tests)."""
    return RobotSpec(joints=tuple(JointLimits(*row) for row in _JOINTS), camera_width=256, camera_height=128,
                     stereo_baseline=0.12)


class FakeRobot(RobotInterface):
    """In-memory robot: safety -> RuckigServo -> state = setpoint. Synchronous like the twin."""

    def __init__(
        self,
        spec: RobotSpec | None = None,
        *,
        seed: int = 0,
        control_rate_hz: float = 10.0,
        servo_rate_hz: float = 240.0,
        home: np.ndarray | None = None,
        noise: int = 3,
    ) -> None:
        self.spec = spec if spec is not None else make_test_spec()
        self.control_period = 1.0 / control_rate_hz
        self.limits = limits_from_spec(self.spec, self.control_period)
        self.servo = RuckigServo(self.spec, servo_rate_hz, self.control_period)
        self.seed = int(seed)
        self.noise = int(noise)
        self.home = np.array(TEST_HOME if home is None else home, dtype=np.float64)
        self.setpoints: list = []  # every servo setpoint since reset (tests inspect them)
        self._pos = self.home.copy()
        self._vel = np.zeros_like(self._pos)
        self._applied = self._pos.copy()
        self._period_index = 0
        self._closed = False
        self._ready = False

    def reset(self, home: np.ndarray | None = None) -> Observation:
        q = np.array(self.home if home is None else home, dtype=np.float64)
        self.servo.reset(q)
        self._pos = np.clip(q, self.spec.lower, self.spec.upper)
        self._vel = np.zeros_like(self._pos)
        self._applied = self._pos.copy()
        self._period_index = 0
        self.setpoints = []
        self._ready = True
        return self.observe()

    def command(self, target: np.ndarray | None) -> CommandResult:
        self._require()
        res = apply_safety(target, self._applied, self.limits)
        if target is not None:
            self.servo.set_target(res.applied)  # refused: re-target the previous one, i.e. hold
        for _ in range(self.servo.ticks_per_period):
            sp = self.servo.step()
            self.setpoints.append(sp)
            self._pos, self._vel = sp.position, sp.velocity
        self._applied = res.applied.copy()
        self._period_index += 1
        return res

    def observe(self) -> Observation:
        self._require()
        left, right = self._render()
        return Observation.from_motor(left, right, self._pos, self._vel, timestamp=self._period_index * self.control_period)

    def close(self) -> None:
        self._closed = True

    def _require(self) -> None:
        if self._closed:
            raise RuntimeError("FakeRobot is closed")
        if not self._ready:
            raise RuntimeError("FakeRobot: call reset() first")

    def _render(self) -> tuple[np.ndarray, np.ndarray]:
        h, w = self.spec.camera_height, self.spec.camera_width
        q = self._pos
        ys, xs = np.mgrid[0:h, 0:w]
        base = np.empty((h, w, 3), dtype=np.float64)
        base[..., 0] = 40 + 150 * xs / w
        base[..., 1] = 40 + 150 * ys / h
        base[..., 2] = 100 + 60 * np.sin(q[11]) + 50 * q[12]
        cx = w / 2 + 40 * q[0] + 20 * q[2] + 10 * q[9]
        cy = h / 2 + 25 * (q[1] + 0.5) + 10 * q[10]
        size = 10 + 150 * (q[7] + q[8])
        disparity = 12 + 10 * q[12]
        rng = np.random.default_rng([self.seed, self._period_index])
        images = []
        for shift in (0.0, -disparity):
            img = base.copy()
            inside = (np.abs(xs - (cx + shift)) <= size / 2) & (np.abs(ys - cy) <= size / 2)
            img[inside] = (230.0, 60.0 + 40 * q[3], 30.0)
            img += rng.integers(0, self.noise + 1, size=img.shape)
            images.append(np.clip(img, 0, 255).astype(np.uint8))
        return images[0], images[1]
