"""robot_hal.servo.RuckigServo: reaching targets in about one period, feed-forward tracking, limits
never exceeded over many seeded random target streams, the two-period watchdog, clear errors."""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from fake_robot import TEST_HOME, make_test_spec  # noqa: E402

from robot_hal.interface import RobotSpec  # noqa: E402
from robot_hal.safety import apply_safety, limits_from_spec  # noqa: E402
from robot_hal.servo import RuckigServo, ServoError, Setpoint  # noqa: E402

SPEC = make_test_spec()
PERIOD = 0.1
RATE = 240.0
DT = 1.0 / RATE


def make_servo(spec: RobotSpec = SPEC) -> RuckigServo:
    servo = RuckigServo(spec, RATE, PERIOD)
    servo.reset(TEST_HOME)
    return servo


def run(servo: RuckigServo, n: int) -> list[Setpoint]:
    return [servo.step() for _ in range(n)]


def test_ticks_per_period_and_rate_validation():
    assert RuckigServo(SPEC, 240.0, 0.1).ticks_per_period == 24
    assert RuckigServo(SPEC, 500.0, 0.02).ticks_per_period == 10
    with pytest.raises(ValueError, match="whole number of ticks"):
        RuckigServo(SPEC, 250.0, 1 / 15)
    with pytest.raises(ValueError, match="servo_rate_hz"):
        RuckigServo(SPEC, 0.0, 0.1)


def test_invalid_limits_name_the_dof():
    joints = list(SPEC.joints)
    joints[4] = dataclasses.replace(joints[4], max_jerk=0.0)
    with pytest.raises(ValueError, match=r"max_jerk of DoF 4 \(arm_j5\)"):
        RuckigServo(dataclasses.replace(SPEC, joints=tuple(joints)), RATE, PERIOD)


def test_step_before_reset_and_bad_targets_raise():
    servo = RuckigServo(SPEC, RATE, PERIOD)
    with pytest.raises(ServoError, match="reset"):
        servo.step()
    with pytest.raises(ServoError, match="reset"):
        servo.set_target(TEST_HOME)
    servo.reset(TEST_HOME)
    with pytest.raises(ValueError, match=r"\(13,\)"):
        servo.set_target(np.zeros(12))
    bad = TEST_HOME.copy()
    bad[6] = np.nan
    with pytest.raises(ServoError, match=r"DoF 6 \(arm_j7\)"):
        servo.set_target(bad)


def test_ruckig_failure_is_wrapped_naming_the_dof():
    servo = make_servo()
    servo.set_target(TEST_HOME + 0.01)
    base = servo._groups[2]  # base x, y, yaw
    assert base.idx.tolist() == [9, 10, 11]
    base.inp.max_velocity = [0.5, 0.5, -1.0]  # corrupt the planner input to provoke a ruckig error
    with pytest.raises(ServoError, match=r"DoF 11 \(base_yaw\)"):
        servo.step()


def test_ruckig_boundary_failure_is_retried_within_limits():
    """A rest-to-rest move of exactly 2·a³/j² (torso: 2·0.5³/5² = 0.01 m = its max step) makes
    ruckig 0.19.4 fail; the servo re-plans with a marginally lower jerk limit and gets there."""
    spec_torso = SPEC.joints[12]
    d = 2 * spec_torso.max_acceleration**3 / spec_torso.max_jerk**2
    assert d == pytest.approx(spec_torso.max_velocity * PERIOD)  # the test spec sits on the corner
    servo = make_servo()
    target = TEST_HOME.copy()
    target[12] += d
    sps = []
    for _ in range(6):  # 4·a/j = 0.4 s rest to rest; re-sent every period (else the watchdog stops it)
        servo.set_target(target)
        sps += run(servo, servo.ticks_per_period)
    assert servo.retries >= 1
    np.testing.assert_allclose(sps[-1].position, target, atol=1e-9)
    A = np.array([s.acceleration for s in sps])
    assert np.all(np.abs(np.diff(A, axis=0)) <= SPEC.max_jerk * DT * (1 + 1e-6))


def test_reset_holds_at_rest():
    servo = make_servo()
    assert servo.stopped
    for sp in run(servo, 50):
        np.testing.assert_array_equal(sp.position, TEST_HOME)
        assert not sp.velocity.any() and not sp.acceleration.any()


def test_small_target_reached_in_one_period_at_rest():
    servo = make_servo()
    target = TEST_HOME + 0.002 * limits_from_spec(SPEC, PERIOD).max_step
    servo.set_target(target)
    assert not servo.stopped
    sps = run(servo, servo.ticks_per_period)
    np.testing.assert_allclose(sps[-1].position, target, atol=1e-9)
    np.testing.assert_allclose(sps[-1].velocity, 0.0, atol=1e-9)  # first target: zero feed-forward
    assert not np.allclose(sps[len(sps) // 2].position, target, atol=1e-6)  # it did take the period


def test_feed_forward_velocity_of_consecutive_targets():
    servo = make_servo()
    step = 0.02 * limits_from_spec(SPEC, PERIOD).max_step
    for k in range(1, 6):
        servo.set_target(TEST_HOME + k * step)
        sps = run(servo, servo.ticks_per_period)
    np.testing.assert_allclose(sps[-1].position, TEST_HOME + 5 * step, atol=1e-7)
    np.testing.assert_allclose(sps[-1].velocity, step / PERIOD, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("fraction", [0.5, 1.0])
def test_a_fast_start_from_rest_never_backs_away_from_its_targets(fraction):
    """A base told to ramp at half / full speed straight from rest (the reset's own target first, as
    a driver sends it): the feed-forward speed is capped at what the jerk limit reaches within the
    distance, so every setpoint moves towards the targets (before the cap ruckig first reversed
    1.5 / 5 cm to gain run-up with the URDF's base limits), and it settles onto the ramp."""
    servo = make_servo()
    step = fraction * limits_from_spec(SPEC, PERIOD).max_step[9]
    servo.set_target(TEST_HOME)
    sps = run(servo, servo.ticks_per_period)
    lag = []
    for k in range(1, 41):
        target = TEST_HOME.copy()
        target[9] += k * step
        servo.set_target(target)
        sps += run(servo, servo.ticks_per_period)
        lag.append(target[9] - sps[-1].position[9])
    x = np.array([s.position[9] for s in sps])
    v = np.array([s.velocity[9] for s in sps])
    assert np.all(np.diff(x) >= -1e-12) and np.all(v >= -1e-9)
    # then it follows the ramp at the ramp's speed, a constant distance behind
    assert v[-1] == pytest.approx(step / PERIOD, rel=1e-3)
    assert np.ptp(lag[-10:]) < 1e-4 and 0.0 <= lag[-1] < 4 * step
    assert np.all(np.abs(v) <= SPEC.max_velocity[9] + 1e-9)


def test_ramp_distance_is_ruckigs_time_optimal_speed_up():
    """The closed form against ruckig's own velocity-interface plan, triangle and trapezoid profiles."""
    import ruckig

    from robot_hal.servo import ramp_distance

    a, j = 2.0, 10.0
    for v0, v in ((0.0, 0.1), (0.0, 1.5), (0.3, 0.35), (0.2, 1.2)):
        otg, inp, traj = ruckig.Ruckig(1), ruckig.InputParameter(1), ruckig.Trajectory(1)
        inp.control_interface = ruckig.ControlInterface.Velocity
        inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [v0], [0.0]
        inp.target_velocity, inp.target_acceleration = [v], [0.0]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [10.0], [a], [j]
        otg.calculate(inp, traj)
        expected = traj.at_time(traj.duration)[0][0]
        got = float(ramp_distance(np.array(v0), np.array(v), np.array(a), np.array(j)))
        assert got == pytest.approx(expected, rel=1e-9)


def test_tracks_a_slow_sine_closely():
    servo = make_servo()
    amp = 0.1
    errors = []
    for k in range(1, 41):  # 4 s of a 0.5 Hz sine on arm_j1, targets at 10 Hz
        target = TEST_HOME.copy()
        target[0] += amp * np.sin(2 * np.pi * 0.5 * k * PERIOD)
        servo.set_target(target)
        sps = run(servo, servo.ticks_per_period)
        errors.append(abs(sps[-1].position[0] - target[0]))
    # after the first second (start-up from rest), each target is met at the end of its period
    assert max(errors[10:]) < 0.006


def test_arm_tracking_is_not_slowed_by_a_moving_base():
    """Synchronization groups: a fast base ramp (slow to accelerate) must not stretch the arm's plans."""
    servo = make_servo()
    limits = limits_from_spec(SPEC, PERIOD)
    errors = []
    for k in range(1, 41):
        target = TEST_HOME.copy()
        target[0] += 0.1 * np.sin(2 * np.pi * 0.3 * k * PERIOD)
        target[9:11] += 0.8 * limits.max_step[9:11] * k  # base x, y ramp at 80% of the step limit
        servo.set_target(target)
        sps = run(servo, servo.ticks_per_period)
        errors.append(abs(sps[-1].position[0] - target[0]))
        base_lag = abs(sps[-1].position[9] - target[9])
    assert base_lag > 0.01  # the base itself cannot keep up ...
    assert max(errors[10:]) < 1e-3  # ... yet the arm meets its targets


def _random_stream(seed: int, periods: int = 25) -> tuple[list[Setpoint], float]:
    """Random targets through the real safety layer (half of them pushed past the joint range and
    the step limit, some periods skipped); returns every setpoint."""
    rng = np.random.default_rng(seed)
    limits = limits_from_spec(SPEC, PERIOD)
    servo = RuckigServo(SPEC, RATE, PERIOD)
    start = rng.uniform(SPEC.lower, SPEC.upper)
    servo.reset(start)
    applied = start.copy()
    sps = [Setpoint(start.copy(), np.zeros(13), np.zeros(13))]
    for _ in range(periods):
        r = rng.random()
        if r < 0.15:
            target = None  # a missed period (two in a row trigger the watchdog)
        elif r < 0.5:
            target = applied + rng.uniform(-3, 3, 13) * limits.max_step  # beyond the step limit
        elif r < 0.65:
            target = np.where(rng.random(13) < 0.5, SPEC.upper + 0.1, SPEC.lower - 0.1)  # at/over a limit
        else:
            target = applied + rng.uniform(-1, 1, 13) * limits.max_step
        res = apply_safety(target, applied, limits)
        if target is not None:
            servo.set_target(res.applied)
            applied = res.applied
        sps.extend(run(servo, servo.ticks_per_period))
    return sps


@pytest.mark.parametrize("seed", range(60))
def test_limits_never_exceeded_over_random_streams(seed):
    sps = _random_stream(seed)
    P = np.array([s.position for s in sps])
    V = np.array([s.velocity for s in sps])
    A = np.array([s.acceleration for s in sps])
    tol = 1e-9
    assert np.all(P >= SPEC.lower - tol) and np.all(P <= SPEC.upper + tol), "position left the joint range"
    # from consecutive setpoints: |Δp|/dt <= v_max, |Δv|/dt <= a_max, |Δa|/dt <= j_max
    assert np.all(np.abs(np.diff(P, axis=0)) <= SPEC.max_velocity * DT * (1 + 1e-6) + tol)
    assert np.all(np.abs(np.diff(V, axis=0)) <= SPEC.max_acceleration * DT * (1 + 1e-6) + tol)
    assert np.all(np.abs(np.diff(A, axis=0)) <= SPEC.max_jerk * DT * (1 + 1e-6) + tol)
    # and the reported derivatives themselves
    assert np.all(np.abs(V) <= SPEC.max_velocity * (1 + 1e-9))
    assert np.all(np.abs(A) <= SPEC.max_acceleration * (1 + 1e-9))


def test_random_streams_actually_move_fast():
    """Guard for the test above: the streams must exercise the limits, not idle."""
    V = np.array([s.velocity for seed in range(5) for s in _random_stream(seed)])
    A = np.array([s.acceleration for seed in range(5) for s in _random_stream(seed)])
    assert np.max(np.abs(V) / SPEC.max_velocity) > 0.5
    assert np.max(np.abs(A) / SPEC.max_acceleration) > 0.99


def _moving_servo() -> tuple[RuckigServo, np.ndarray]:
    """A servo in steady motion: ten equal steps, so it follows the feed-forward velocity exactly."""
    servo = make_servo()
    step = 0.1 * limits_from_spec(SPEC, PERIOD).max_step
    for k in range(1, 11):
        servo.set_target(TEST_HOME + k * step)
        run(servo, servo.ticks_per_period)
    return servo, step / PERIOD


def test_watchdog_coasts_one_missed_period_then_brakes_and_holds():
    servo, v_ff = _moving_servo()
    # the period after the last target: coasting at the feed-forward velocity, no brake yet
    coast = run(servo, servo.ticks_per_period)
    np.testing.assert_allclose(coast[-1].velocity, v_ff, rtol=1e-6)
    assert not servo.stopped
    # the second missed period: the watchdog brakes
    sps = [servo.step()]
    assert np.all(np.abs(sps[0].velocity) < np.abs(v_ff))  # first tick already decelerates
    brake_bound = v_ff / SPEC.max_acceleration + SPEC.max_acceleration / SPEC.max_jerk  # per-DoF brake time
    n = int(np.ceil(brake_bound.max() / DT)) + 2
    sps += run(servo, n)
    assert servo.stopped
    np.testing.assert_allclose(sps[-1].velocity, 0.0, atol=1e-12)
    held = sps[-1].position
    for sp in run(servo, 30):
        np.testing.assert_array_equal(sp.position, held)
        assert not sp.velocity.any()


def test_stop_then_new_target_starts_from_rest():
    servo, _ = _moving_servo()
    servo.stop()
    while not servo.stopped:
        last = servo.step()
    target = last.position + 1e-5
    servo.set_target(target)
    assert not servo.stopped
    sps = run(servo, servo.ticks_per_period)
    np.testing.assert_allclose(sps[-1].position, target, atol=1e-9)
    np.testing.assert_allclose(sps[-1].velocity, 0.0, atol=1e-9)  # zero feed-forward after a stop


def test_feed_forward_is_limited_near_a_joint_limit():
    """Racing into the torso's upper limit: the planned target velocity shrinks so that coasting a
    period and braking stays inside the range; positions never pass the limit."""
    servo = make_servo()
    limits = limits_from_spec(SPEC, PERIOD)
    applied = TEST_HOME.copy()
    sps = []
    while applied[12] < SPEC.upper[12]:  # full speed up to the limit, then the stream stops
        target = applied.copy()
        target[12] = SPEC.upper[12] + 1.0
        applied = apply_safety(target, applied, limits).applied
        servo.set_target(applied)
        sps += run(servo, servo.ticks_per_period)
    sps += run(servo, 6 * servo.ticks_per_period)  # no more targets: coast one period, then brake
    torso = np.array([s.position[12] for s in sps])
    torso_v = np.array([s.velocity[12] for s in sps])
    assert torso.max() <= SPEC.upper[12]
    # the planner itself stayed inside: wherever the position touches the limit it is at rest
    # (an overshoot would show as a clipped position with the velocity still positive)
    at_limit = torso >= SPEC.upper[12] - 1e-9
    assert at_limit.any() and np.all(np.abs(torso_v[at_limit]) < 1e-6)
    assert np.isclose(torso[-1], SPEC.upper[12], atol=1e-3)
    assert servo.stopped


def test_servo_step_is_cheap():
    """Report the per-tick cost; the bound is loose (shared CI machines), the point is 'µs, not ms'."""
    import time

    servo = make_servo()
    step = 0.2 * limits_from_spec(SPEC, PERIOD).max_step
    times = []
    for k in range(1, 40):
        servo.set_target(TEST_HOME + (k % 5) * step)
        for _ in range(servo.ticks_per_period):
            t0 = time.perf_counter()
            servo.step()
            times.append(time.perf_counter() - t0)
    median = float(np.median(times))
    print(f"RuckigServo.step median {median * 1e6:.1f} us over {len(times)} ticks")
    assert median < 1e-3


class _UnnamedResultOnce:
    """Stands in for ruckig.Ruckig: the first `fails` updates fail as the 0.19.4 binding does for a
    result code its enum lacks (-101), then it delegates to the real generator."""

    def __init__(self, otg, fails: int):
        self.otg, self.fails = otg, fails

    def update(self, inp, out):
        if self.fails > 0:
            self.fails -= 1
            raise ValueError("-101 is not a valid Result.")
        return self.otg.update(inp, out)


def test_a_result_the_binding_cannot_name_is_retried_and_a_persistent_one_is_a_servo_error():
    servo = make_servo()
    g = servo._groups[0]
    g.otg = _UnnamedResultOnce(g.otg, fails=1)
    target = TEST_HOME.copy()
    target[0] += 0.01
    servo.set_target(target)
    run(servo, servo.ticks_per_period)          # no exception escapes: re-planned with a nudged jerk
    assert servo.retries >= 1
    servo = make_servo()
    servo._groups[0].otg = _UnnamedResultOnce(servo._groups[0].otg, fails=10**6)
    servo.set_target(target)
    with pytest.raises(ServoError, match="unnamed result"):
        servo.step()
