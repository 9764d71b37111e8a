"""robot_hal.loop: call order, what the log records, policy errors stop the robot (realtime pacing: test_timing.py,
on a manual clock; the wall clock's figures: benchmarks/bench_loop_timing.py)."""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from fake_robot import TEST_HOME, FakeRobot  # noqa: E402

from robot_hal.interface import MOTOR_DOF  # noqa: E402
from robot_hal.loop import EpisodeLog, PolicyAction, StepRecord, run_episode  # noqa: E402


class TowardGoal:
    """Moves a few DoF toward a goal at a fixed rate; optionally misbehaves at chosen steps."""

    def __init__(self, goal: np.ndarray, *, nan_at=(), wild_at=(), raise_at=None, exc=RuntimeError, sleep_s=0.0):
        self.goal, self.nan_at, self.wild_at, self.raise_at, self.exc, self.sleep_s = goal, nan_at, wild_at, raise_at, exc, sleep_s
        self.resets = 0
        self.seen: list[float] = []

    def reset(self) -> None:
        self.resets += 1
        self.seen = []

    def step(self, obs):
        t = len(self.seen)
        self.seen.append(obs.timestamp)
        if self.sleep_s:
            time.sleep(self.sleep_s)
        if t == self.raise_at:
            raise self.exc("policy blew up")
        q = obs.motor
        target = q + np.clip(self.goal - q, -0.02, 0.02)
        if t in self.nan_at:
            target[5] = np.nan
        if t in self.wild_at:
            target[0] = 100.0
        return PolicyAction(target=target, info={"t": t})


class Recording(FakeRobot):
    def __init__(self, **kw):
        super().__init__(**kw)
        self.commands: list = []

    def command(self, target):
        self.commands.append(None if target is None else np.array(target))
        return super().command(target)


GOAL = TEST_HOME + np.r_[0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.05, 0.0, 0.0]


def test_episode_records_every_step_in_order():
    robot = Recording()
    policy = TowardGoal(GOAL)
    calls = []
    log = run_episode(robot, policy, 12, on_step=lambda t, obs, a, res: calls.append((t, obs.motor, a, res)))
    assert policy.resets == 1 and len(log) == 12 and [c[0] for c in calls] == list(range(12))
    assert log.motor.shape == (12, MOTOR_DOF) and log.applied.shape == (12, MOTOR_DOF)
    np.testing.assert_array_equal(log.motor[0], TEST_HOME)  # obs_0 comes from reset
    for rec, (t, motor, action, res) in zip(log.steps, calls):
        assert isinstance(rec, StepRecord) and rec.t == t
        np.testing.assert_array_equal(rec.motor, motor)
        np.testing.assert_array_equal(rec.target, action.target)
        np.testing.assert_array_equal(rec.applied, res.applied)
        assert rec.latency_s > 0 and action.info["t"] == t
    assert [r.timestamp for r in log.steps] == pytest.approx([0.1 * k for k in range(12)])
    assert policy.seen == [r.timestamp for r in log.steps]  # the policy saw exactly the logged observations
    assert len(robot.commands) == 12 and log.n_refused == 0 and log.n_clipped == 0 and log.n_overruns == 0
    # the final observation is kept, so distances cover the last period too
    assert log.final_motor is not None and not np.array_equal(log.final_motor, log.motor[-1])


def test_distances_and_latency_summary():
    motors = [np.zeros(MOTOR_DOF) for _ in range(3)]
    motors[1][9:11] = (3.0, 4.0)  # base moves 5 m, then back 5 m
    motors[1][0] = 0.5
    motors[2][0] = -0.25  # arm j1: 0.5 + 0.75
    steps = [StepRecord(t, 0.1 * t, m, None, m, False, np.zeros(13, bool), [], 0.01 * (t + 1)) for t, m in enumerate(motors[:2])]
    log = EpisodeLog(steps=steps, final_motor=motors[2])
    assert log.base_distance == pytest.approx(10.0)
    assert log.arm_distance == pytest.approx(1.25)
    s = log.latency_summary()
    assert s["max"] == pytest.approx(0.02) and s["mean"] == pytest.approx(0.015)
    empty = EpisodeLog(steps=[])
    assert empty.motor.shape == (0, MOTOR_DOF) and empty.base_distance == 0.0 and empty.latency_summary()["max"] == 0.0


def test_distances_of_a_real_episode_match_the_motion():
    log = run_episode(FakeRobot(), TowardGoal(GOAL), 30)
    traj = np.vstack([log.motor, log.final_motor])
    assert log.base_distance == pytest.approx(np.linalg.norm(np.diff(traj[:, 9:11], axis=0), axis=1).sum())
    assert log.base_distance > 0.1  # it went most of the way to (0.1, 0.05)
    assert log.arm_distance > 0.15


def test_refusals_and_clips_are_counted():
    log = run_episode(FakeRobot(), TowardGoal(GOAL, nan_at=(2, 5), wild_at=(4,)), 8)
    assert log.n_refused == 2 and log.steps[2].refused and log.steps[5].refused
    assert log.steps[4].clipped[0] and not log.steps[3].clipped.any()
    # the jump back after the wild target may be step-clipped too: count from the records
    assert log.n_clipped == sum(bool(r.clipped.any()) for r in log.steps) >= 1
    assert any("DoF 0" in r for r in log.steps[4].reasons)
    assert any("DoF 5" in r for r in log.steps[2].reasons)


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_policy_error_stops_the_robot_then_propagates(exc):
    robot = Recording()
    with pytest.raises(exc, match="policy blew up"):
        run_episode(robot, TowardGoal(GOAL, raise_at=3, exc=exc), 10)
    assert len(robot.commands) == 4 and robot.commands[-1] is None  # 3 targets, then "no new target"


def test_home_is_passed_to_reset():
    home = TEST_HOME.copy()
    home[9] = 1.0
    log = run_episode(FakeRobot(), TowardGoal(home), 2, home=home)
    np.testing.assert_array_equal(log.motor[0], home)


def test_a_policy_trained_at_another_control_rate_is_refused_before_the_robot_moves():
    robot = FakeRobot()  # 10 Hz
    policy = TowardGoal(TEST_HOME.copy())
    policy.control_rate_hz = 15.0
    with pytest.raises(ValueError, match="trained at 15 Hz but the robot runs at 10 Hz"):
        run_episode(robot, policy, 3)
    assert policy.resets == 0
    policy.control_rate_hz = 10.0
    assert len(run_episode(robot, policy, 2).steps) == 2
