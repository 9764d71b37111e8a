"""The timing logic of the control loop and the watchdogs, on a manual clock (robot_hal.clock): exact
and independent of the machine's load. What the wall clock achieves: benchmarks/bench_loop_timing.py."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from fake_clock import FakeClock  # noqa: E402
from fake_robot import TEST_HOME, FakeRobot  # noqa: E402
from zmq_helpers import HoldingFakeRobot  # noqa: E402

from robot_hal.loop import PolicyAction, run_episode  # noqa: E402
from robot_hal.protocol import encode, pack_vec  # noqa: E402
from robot_hal.real_driver import stream_ticks_due  # noqa: E402
from robot_hal.zmq_server import RobotServer  # noqa: E402

PERIOD = 1 / 32  # 32 Hz: a binary fraction, so sums of periods are exact


class Busy:
    """Holds the robot at home; each step takes `busy[t]` seconds of the manual clock."""

    def __init__(self, clock: FakeClock, busy: list[float]) -> None:
        self.clock, self.busy, self.t = clock, busy, 0

    def reset(self) -> None:
        self.t = 0

    def step(self, obs) -> PolicyAction:
        self.clock.advance(self.busy[self.t])
        self.t += 1
        return PolicyAction(target=TEST_HOME.copy())


def _episode(busy: list[float]):
    clock = FakeClock()
    robot = FakeRobot(control_rate_hz=1 / PERIOD, servo_rate_hz=512.0)
    start = clock.now
    log = run_episode(robot, Busy(clock, busy), len(busy), realtime=True, clock=clock)
    return log, clock, start


def test_a_fast_policy_sleeps_to_every_deadline_and_never_overruns():
    log, clock, start = _episode([2**-8] * 10)
    assert log.n_overruns == 0
    assert clock.sleeps == [PERIOD - 2**-8] * 10
    assert clock.now - start == 10 * PERIOD   # exactly one period per step
    assert np.all(log.latency == 2**-8)                                  # latency on the same clock


def test_a_slow_step_is_an_overrun_of_exactly_its_lateness_and_the_loop_reanchors_without_bursting():
    log, clock, start = _episode([PERIOD + 2**-7, 0.0, 0.0, 2 * PERIOD, 0.0])
    over = [r.overrun_s for r in log.steps]
    assert over == [2**-7, 0.0, 0.0, PERIOD, 0.0]
    assert log.n_overruns == 2
    # after an overrun the next period is a whole period from then: full sleeps, no catch-up burst
    assert clock.sleeps == [PERIOD, PERIOD, PERIOD]


def test_not_realtime_never_sleeps():
    clock = FakeClock()
    log = run_episode(FakeRobot(), Busy(clock, [0.5] * 3), 3, clock=clock)
    assert clock.sleeps == [] and log.n_overruns == 0


# ------------------------------------------------------------------------------ robot server watchdog
IDENT = b"client-1"


def _server(clock: FakeClock) -> RobotServer:
    return RobotServer(HoldingFakeRobot(control_rate_hz=1 / PERIOD, servo_rate_hz=512.0), bind="tcp://127.0.0.1:*",
                       clock=clock)


def _send(s: RobotServer, kind: str, seq: int, **fields) -> None:
    s._handle([IDENT, encode(kind, seq, **fields)])


def _reset_and_target(s: RobotServer, n: int = 1) -> None:
    _send(s, "reset", 1, home=None, episode=None, images="raw", quality=90)
    for k in range(1, n + 1):
        _send(s, "target", 1 + k, x=pack_vec(TEST_HOME), epoch=s.epoch, n=k)


def test_the_server_holds_exactly_two_control_periods_after_the_last_fresh_target():
    clock = FakeClock()
    s = _server(clock)
    try:
        _reset_and_target(s)
        assert not s.holding
        t_fresh = clock.now
        clock.advance(2 * PERIOD - 2**-20)
        s._housekeeping(clock.now)
        assert not s.holding, "the watchdog fired before two periods"
        clock.advance(2**-20)
        s._housekeeping(clock.now)
        assert s.holding and s.stats["holds"] == 1 and s.backend.holds == 1
        when, since = s.hold_events[0]
        assert when - t_fresh == 2 * PERIOD and since == 2 * PERIOD
    finally:
        s._close()


def test_a_fresh_target_each_period_keeps_the_server_commanding():
    clock = FakeClock()
    s = _server(clock)
    try:
        _reset_and_target(s)
        for k in range(2, 30):
            clock.advance(PERIOD)
            s._housekeeping(clock.now)
            _send(s, "target", 100 + k, x=pack_vec(TEST_HOME), epoch=s.epoch, n=k)
            s._housekeeping(clock.now)
        assert not s.holding and s.stats["holds"] == 0
        assert s.stats["ticks"] == pytest.approx(29, abs=1)  # one backend command per period on the grid
    finally:
        s._close()


# ------------------------------------------------------------------------------ driver stream watchdog
@pytest.mark.parametrize("late_ticks, due", [(0.0, 1), (0.4, 1), (1.0, 2), (2.5, 3), (4.0, 5)])
def test_a_late_servo_wake_up_steps_every_tick_it_missed(late_ticks, due):
    dt = 1 / 240
    assert stream_ticks_due(late_ticks * dt, dt, timeout=0.05) == (due, None)


def test_a_wake_up_later_than_the_stream_timeout_is_a_fault_naming_it():
    due, fault = stream_ticks_due(0.0501, 1 / 240, timeout=0.05)
    assert due == 0 and "50.1 ms late" in fault and "stream_timeout_s=0.05" in fault
    assert stream_ticks_due(0.05, 1 / 240, timeout=0.05)[1] is None  # at the limit: still on time
