"""The RobotInterface contract, one suite over every backend (robot_hal.interface).

Backends: the in-memory FakeRobot (tests/robot_hal/fake_robot.py), the PyBullet twin
(robot_hal.pybullet_robot.PyBulletRobot, test id `pybullet_robot`) and the hardware driver
(robot_hal.real_driver.RealRobotDriver on an in-memory transport, tests/robot_hal/memory_transport.py,
test id `real_driver`). A new backend joins by adding a factory to BACKENDS. The driver runs on the
wall clock, as hardware does (`command` returns at once; its stream thread moves the robot), so the
suite paces each of its commands to one control period, and the two checks that only a synchronous
backend can pass (timestamps exactly one period apart, bit-identical reruns) are skipped for it. Checked: observation shapes, dtypes and units; observations own their memory;
a ramped reachable target is tracked; non-finite commands are refused and the robot holds;
out-of-range commands are clipped and reported; `command(None)` brings the robot to rest; same
seed + same command stream -> bit-identical observations; motion never faster than max_velocity.
The servo's own velocity/acceleration/jerk invariants over many random streams live in test_servo.py.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from fake_robot import TEST_HOME, FakeRobot  # noqa: E402
from memory_transport import ready_driver  # noqa: E402

from robot_hal.interface import ARM_AND_FINGERS, BASE_AND_LIFT, MOTOR_DOF, Observation, RobotInterface  # noqa: E402
from robot_hal.safety import limits_from_spec  # noqa: E402


def _fake(render: bool, seed: int) -> RobotInterface:
    return FakeRobot(seed=seed)


def _pybullet(render: bool, seed: int) -> RobotInterface:
    mod = pytest.importorskip("robot_hal.pybullet_robot")
    return mod.PyBulletRobot(render=render)  # deterministic by construction (no pixel noise by default)


class _Paced:
    """A wall-clock backend whose `command` then waits out the rest of its control period, so the
    suite's "one command = one period" reads the same as for a synchronous backend."""

    realtime = True

    def __init__(self, robot: RobotInterface, home: np.ndarray) -> None:
        self._robot, self._home, self._deadline = robot, home, None

    def __getattr__(self, name):
        return getattr(self._robot, name)

    def reset(self, home=None):  # None: the test robot's home (the driver's own is the shipped URDF's)
        obs = self._robot.reset(self._home if home is None else home)
        self._deadline = time.monotonic()
        return obs

    def command(self, target):
        res = self._robot.command(target)
        self._deadline = max(self._deadline + self.control_period, time.monotonic())
        time.sleep(max(0.0, self._deadline - time.monotonic()))
        return res


def _real_driver(tmp_path: Path):
    def make(render: bool, seed: int) -> RobotInterface:
        folder = tmp_path / f"driver{len(list(tmp_path.iterdir()))}"
        folder.mkdir()
        driver, _ = ready_driver(folder, TEST_HOME)
        return _Paced(driver, TEST_HOME)
    return make


BACKENDS: list = [
    pytest.param(_fake, id="fake"),
    pytest.param(_pybullet, id="pybullet_robot"),
    pytest.param("real_driver", id="real_driver"),
]


def _synchronous_only(robot) -> None:
    if getattr(robot, "realtime", False):
        pytest.skip("a wall-clock backend's timestamps and reruns are not exact (module docstring)")


@pytest.fixture(params=BACKENDS)
def make_robot(request, tmp_path):
    created: list[RobotInterface] = []
    factory = _real_driver(tmp_path) if request.param == "real_driver" else request.param

    def make(render: bool = False, seed: int = 0) -> RobotInterface:
        robot = factory(render, seed)
        created.append(robot)
        return robot

    yield make
    for robot in created:
        robot.close()


# ---------------------------------------------------------------------------- helpers
def _offsets(robot: RobotInterface, home: np.ndarray) -> np.ndarray:
    """A reachable displacement per DoF: 3% of its range (at most 0.15 rad|m), toward the roomier side."""
    lo, hi = robot.spec.lower, robot.spec.upper
    size = np.minimum(0.03 * (hi - lo), 0.15)
    return np.where(hi - home >= home - lo, size, -size)


def _ramp(robot: RobotInterface, start: np.ndarray, goal: np.ndarray, fraction: float = 0.5) -> list[np.ndarray]:
    """Targets from start to goal, each period at most `fraction` of the step limit."""
    max_step = limits_from_spec(robot.spec, robot.control_period).max_step * fraction
    n = int(np.ceil(np.max(np.abs(goal - start) / max_step)))
    return [start + (goal - start) * k / n for k in range(1, n + 1)]


def _rest_periods(robot: RobotInterface) -> int:
    """Periods after which a robot that stopped receiving targets must be at rest: the watchdog's two
    periods, a worst-case brake from max velocity (v/a + a/j per DoF), and a margin."""
    s = robot.spec
    brake = np.max(s.max_velocity / s.max_acceleration + s.max_acceleration / s.max_jerk)
    return 2 + int(np.ceil(brake / robot.control_period)) + 2


def _obs_arrays(obs: Observation) -> dict[str, np.ndarray]:
    return {k: getattr(obs, k) for k in ("left", "right", "arm_position", "arm_velocity", "base", "base_velocity")}


# ---------------------------------------------------------------------------- the contract
def test_observation_shapes_dtypes_units(make_robot):
    robot = make_robot(render=True)
    spec = robot.spec
    obs = robot.reset()
    for o in (obs, robot.observe()):
        for eye in (o.left, o.right):
            assert eye.shape == (spec.camera_height, spec.camera_width, 3) == (128, 256, 3)
            assert eye.dtype == np.uint8
        assert obs.left.std() > 0 and obs.right.std() > 0, "blank images"
        for key, part in (("arm_position", ARM_AND_FINGERS), ("arm_velocity", ARM_AND_FINGERS), ("base", BASE_AND_LIFT), ("base_velocity", BASE_AND_LIFT)):
            n = len(range(MOTOR_DOF)[part])
            a = getattr(o, key)
            assert a.shape == (n,) and a.dtype == np.float64 and np.all(np.isfinite(a)), key
        assert o.motor.shape == (MOTOR_DOF,)
        assert np.all(o.motor >= spec.lower - 1e-6) and np.all(o.motor <= spec.upper + 1e-6)
        assert np.all(np.abs(np.concatenate([o.arm_velocity, o.base_velocity])) <= spec.max_velocity * 1.05)
        assert isinstance(o.timestamp, float)
    _synchronous_only(robot)
    t0 = robot.observe().timestamp
    for k in range(1, 3):
        robot.command(None)
        assert robot.observe().timestamp == pytest.approx(t0 + k * robot.control_period, abs=1e-9)


def test_observations_own_their_memory(make_robot):
    robot = make_robot(render=True)
    robot.reset()
    first = robot.observe()
    snapshot = {k: v.copy() for k, v in _obs_arrays(first).items()}
    for a in _obs_arrays(first).values():
        a[...] = 7  # scribble over everything the caller got
    second = robot.observe()
    for key, a in _obs_arrays(second).items():
        np.testing.assert_array_equal(a, snapshot[key], err_msg=f"{key} changed when the previous observation was mutated")
        assert not np.shares_memory(a, getattr(first, key))
    robot.command(None)
    third = robot.observe()
    for key, a in _obs_arrays(third).items():
        assert not np.shares_memory(a, getattr(second, key)), key


def test_ramped_target_is_tracked_never_faster_than_max_velocity(make_robot):
    robot = make_robot()
    first = robot.reset()
    home = first.motor
    goal = home + _offsets(robot, home)
    seen = [first]
    for target in _ramp(robot, home, goal):
        res = robot.command(target)
        assert not res.refused and not res.clipped.any(), res.reasons
        seen.append(robot.observe())
    for _ in range(10):  # keep sending the goal while the servo settles
        robot.command(goal)
        seen.append(robot.observe())
    motors = np.array([o.motor for o in seen])
    final = motors[-1]
    err = np.abs(final - goal)
    tol = 0.1 * np.abs(goal - home) + 1e-4
    assert np.all(err <= tol), f"tracking error {err} above {tol} at DoF {np.flatnonzero(err > tol).tolist()}"
    step = np.abs(np.diff(motors, axis=0))
    # the time between observations: one control period on a synchronous backend, the wall clock's on hardware
    dt = np.maximum(np.diff([o.timestamp for o in seen]), robot.control_period)[:, None]
    limit = robot.spec.max_velocity * dt
    assert np.all(step <= limit * 1.1 + 1e-4), f"moved faster than max_velocity at DoF {np.flatnonzero((step > limit * 1.1 + 1e-4).any(axis=0)).tolist()}"


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_command_refused_and_robot_holds(make_robot, bad):
    robot = make_robot()
    held = robot.reset().motor
    for _ in range(2):  # let a physics backend settle first
        robot.command(held)
    before = robot.observe().motor
    target = held.copy()
    target[3] = bad
    res = robot.command(target)
    assert res.refused
    np.testing.assert_array_equal(res.applied, held)  # the last applied target
    assert any("DoF 3" in r for r in res.reasons), res.reasons
    after = robot.observe().motor
    np.testing.assert_allclose(after, before, atol=2e-3)


def test_out_of_range_command_clipped_and_reported(make_robot):
    robot = make_robot()
    home = robot.reset().motor
    spec = robot.spec
    span = spec.upper - spec.lower
    target = home.copy()
    target[0] = spec.upper[0] + 0.5 * span[0]
    target[9] = spec.lower[9] - 0.5 * span[9]
    res = robot.command(target)
    assert not res.refused
    assert res.clipped[0] and res.clipped[9] and res.clipped.sum() == 2
    max_step = limits_from_spec(spec, robot.control_period).max_step
    assert spec.lower[0] <= res.applied[0] <= spec.upper[0] and res.applied[0] <= home[0] + max_step[0] + 1e-12
    assert spec.lower[9] <= res.applied[9] and res.applied[9] >= home[9] - max_step[9] - 1e-12
    text = "\n".join(res.reasons)
    assert f"DoF 0 ({spec.names[0]})" in text and f"DoF 9 ({spec.names[9]})" in text
    assert f"{spec.upper[0]:.6g}" in text and f"{spec.lower[9]:.6g}" in text
    np.testing.assert_array_equal(res.requested, target)


def test_no_target_brings_the_robot_to_rest(make_robot):
    robot = make_robot()
    home = robot.reset().motor
    for target in _ramp(robot, home, home + _offsets(robot, home))[:3]:  # leave it mid-ramp, moving
        robot.command(target)
    obs = robot.observe()
    moving = np.abs(np.concatenate([obs.arm_velocity, obs.base_velocity])) / robot.spec.max_velocity
    assert moving.max() > 0.1, "the robot should be moving before the targets stop"
    for _ in range(_rest_periods(robot)):
        robot.command(None)
    rest = robot.observe()
    vel = np.abs(np.concatenate([rest.arm_velocity, rest.base_velocity]))
    assert np.all(vel <= 0.01 * robot.spec.max_velocity), f"still moving: {vel}"
    robot.command(None)
    np.testing.assert_allclose(robot.observe().motor, rest.motor, atol=1e-3)


def test_same_seed_same_commands_bit_identical(make_robot):
    def rollout(seed: int) -> list[Observation]:
        robot = make_robot(render=True, seed=seed)
        _synchronous_only(robot)
        obs = [robot.reset()]
        rng = np.random.default_rng(11)
        max_step = limits_from_spec(robot.spec, robot.control_period).max_step
        q = obs[0].motor
        for k in range(5):
            target = None if k == 3 else q + rng.uniform(-0.5, 0.5, MOTOR_DOF) * max_step
            robot.command(target)
            obs.append(robot.observe())
            q = obs[-1].motor
        return obs

    a, b = rollout(0), rollout(0)
    for oa, ob in zip(a, b):
        for key, arr in _obs_arrays(oa).items():
            assert np.array_equal(arr, getattr(ob, key)), key
        assert oa.timestamp == ob.timestamp
    assert not np.array_equal(a[0].motor, a[-1].motor), "the rollout should move"
