"""robot_hal.real_driver: refuses to move until configured, clear config/calibration errors, and —
with an in-memory transport — streams jerk-limited setpoints, stops on the watchdog, faults safely."""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from fake_robot import TEST_HOME, make_test_spec  # noqa: E402
from memory_transport import OFFSETS, READY, MemoryTransport, raw, write_calibration, write_config  # noqa: E402

from robot_hal import real_driver  # noqa: E402
from robot_hal.real_driver import (  # noqa: E402
    ConfigError,
    HardwareFault,
    HardwareNotConfigured,
    JointState,
    RealRobotDriver,
    Transport,
    load_calibration,
    load_config,
)
from robot_hal.safety import limits_from_spec  # noqa: E402

SPEC = make_test_spec()


@pytest.fixture
def ready(tmp_path):
    """A configured driver on a MemoryTransport that starts exactly at TEST_HOME."""
    write_calibration(tmp_path)
    transports = []

    def make(start=TEST_HOME, **kw):
        t = MemoryTransport(raw(start), **kw)
        transports.append(t)
        return RealRobotDriver.from_config(write_config(tmp_path, READY), spec=SPEC, transport=t), t

    drivers = []

    def factory(**kw):
        d, t = make(**kw)
        drivers.append(d)
        return d, t

    yield factory
    for d in drivers:
        d.close()


# ---------------------------------------------------------------------------- not configured
def test_unconfigured_driver_refuses_listing_what_is_missing(tmp_path):
    cfg = write_config(tmp_path, "control_rate_hz = 10.0\n")
    driver = RealRobotDriver.from_config(cfg, spec=SPEC)
    for call in (lambda: driver.reset(TEST_HOME), lambda: driver.command(TEST_HOME), driver.observe):
        with pytest.raises(HardwareNotConfigured) as e:
            call()
        msg = str(e.value)
        assert "transport.kind is 'none'" in msg and "zmq, ros2, tcp" in msg and "Transport" in msg
        assert "calibration file not set" in msg and str(cfg) in msg
    driver.close()
    driver.close()  # idempotent


def test_kind_without_implementation_or_address_is_reported(tmp_path):
    write_calibration(tmp_path)
    cfg = write_config(tmp_path, 'calibration = "calibration.toml"\n[transport]\nkind = "ros2"\n')
    driver = RealRobotDriver.from_config(cfg, spec=SPEC)
    with pytest.raises(HardwareNotConfigured) as e:
        driver.observe()
    msg = str(e.value)
    assert "'ros2' but no transport is registered" in msg and "transport.address is empty" in msg
    assert "calibration" not in msg.split("Missing:")[1]


def test_registered_transport_is_built_from_the_config(tmp_path, monkeypatch):
    write_calibration(tmp_path)
    made = []

    def factory(config):
        made.append(config.transport.address)
        return MemoryTransport(raw(TEST_HOME))

    monkeypatch.setitem(real_driver.TRANSPORTS, "tcp", factory)
    driver = RealRobotDriver.from_config(write_config(tmp_path, READY), spec=SPEC)
    assert made == ["10.0.0.2:5000"] and driver.missing() == []
    with pytest.raises(ValueError, match="zmq, ros2, tcp"):
        real_driver.register_transport("none", factory)


def test_spec_comes_from_the_urdf(tmp_path):
    urdf_spec = pytest.importorskip("robot_hal.urdf_spec")
    cfg = write_config(tmp_path, f'urdf = "{urdf_spec.DEFAULT_URDF}"\n')
    driver = RealRobotDriver.from_config(cfg)
    assert driver.spec.names == urdf_spec.load_robot_spec().names
    assert driver.servo.ticks_per_period == 24


# ---------------------------------------------------------------------------- config errors
@pytest.mark.parametrize(
    "body, needles",
    [
        ("control_rate = 10.0\n", ["unknown key 'control_rate'", "allowed keys", "control_rate_hz", "transport",
                                   "did you mean 'control_rate_hz'"]),
        ('[transport]\nkind = "tcp"\nport = 5\n', ["transport: unknown key 'port'",
                                                   "'kind', 'address', 'timeout_s', 'images', 'jpeg_quality', 'server_key', 'client_key'"]),
        ('control_rate_hz = "10"\n', ["control_rate_hz: expected a number", "got '10'"]),
        ("servo_rate_hz = true\n", ["servo_rate_hz: expected a number", "got True"]),
        ("[cameras]\nleft = 1.5\n", ["cameras.left: expected an integer or a string", "got 1.5"]),
        ('[transport]\nkind = "can"\n', ["transport.kind: 'can' is not allowed", "'none', 'zmq', 'ros2', 'tcp'"]),
        ("control_rate_hz = -1.0\n", ["control_rate_hz: -1.0 is out of range; allowed: > 0"]),
        ("control_rate_hz = 7.0\n", ["servo_rate_hz / control_rate_hz must be a whole number"]),
        ('calibration = "nope.toml"\n', ["'calibration' points to", "nope.toml", "does not exist"]),
        ("control_rate_hz = = 3\n", ["not valid TOML"]),
        ("transport = 3\n", ["transport: expected a table of keys"]),
    ],
)
def test_bad_config_files_give_clear_errors(tmp_path, body, needles):
    cfg = write_config(tmp_path, body)
    with pytest.raises(ConfigError) as e:
        load_config(cfg)
    msg = str(e.value)
    assert str(cfg) in msg
    for needle in needles:
        assert needle in msg, (needle, msg)


def test_missing_config_file(tmp_path):
    with pytest.raises(ConfigError, match="missing.toml: robot config not found"):
        RealRobotDriver.from_config(tmp_path / "missing.toml", spec=SPEC)


def test_example_config_loads_and_refuses_to_move():
    example = Path(__file__).parents[2] / "configs" / "real_robot.example.toml"
    cfg = load_config(example)
    assert cfg.transport.kind == "none" and cfg.calibration is None
    driver = RealRobotDriver(cfg, spec=SPEC)
    with pytest.raises(HardwareNotConfigured, match="calibration file not set"):
        driver.reset(TEST_HOME)


@pytest.mark.parametrize(
    "mutate, needle",
    [
        (lambda p: p.write_text("colour = 1\n" + p.read_text()), "unknown key 'colour'"),
        (lambda p: p.write_text(p.read_text().replace("[0.0, 0.0, 1.0]]", "[0.0, 0.0, 1.0], [1.0, 1.0, 1.0]]", 1)), "cameras.left.K' must have shape (3, 3)"),
        (lambda p: p.write_text(p.read_text().replace("distortion = [0.01, -0.002, 0.0, 0.0, 0.0]", "distortion = [0.1]", 1)), "distortion must have 4, 5 or 8"),
        (lambda p: p.write_text(p.read_text().replace("[[1.0, 0.0, 0.0, 0.2]", "[[2.0, 0.0, 0.0, 0.2]", 1)), "rigid transform"),
        (lambda p: p.write_text(p.read_text().replace("format = 1", "format = 2")), "format 1"),
        (lambda p: p.write_text(p.read_text() + "elbow = 0.1\n"), "unknown joint 'elbow'"),
        (lambda p: p.write_text(p.read_text().replace("width = 256", "width = 640")), "640x128 px but the robot spec expects 256x128"),
    ],
)
def test_bad_calibration_files_give_clear_errors(tmp_path, mutate, needle):
    cal = write_calibration(tmp_path)
    mutate(cal)
    cfg = write_config(tmp_path, 'calibration = "calibration.toml"\n')
    with pytest.raises(ConfigError) as e:
        RealRobotDriver.from_config(cfg, spec=SPEC)
    assert needle in str(e.value) and str(cal) in str(e.value)


def test_calibration_is_parsed(tmp_path):
    cal = load_calibration(write_calibration(tmp_path))
    assert cal.left.K[0, 0] == 200.0 and cal.right.T_base_camera[1, 3] == -0.06
    assert cal.joint_offsets == OFFSETS
    np.testing.assert_array_equal(cal.offsets_for(SPEC, tmp_path)[[0, 9]], [0.01, -0.002])


# ---------------------------------------------------------------------------- streaming
def _check_stream_limits(driver, transport):
    P, V, A = transport.arrays()
    dt = driver.servo.servo_period
    k = 1 + driver.stream_stats["missed_ticks"]  # a late wake-up skips ticks: allow that many per sample
    assert np.all(np.abs(V) <= SPEC.max_velocity * (1 + 1e-9))
    assert np.all(np.abs(A) <= SPEC.max_acceleration * (1 + 1e-9))
    assert np.all(np.abs(np.diff(A, axis=0)) <= SPEC.max_jerk * dt * k * (1 + 1e-6)), "jerk limit exceeded"
    assert np.all(np.abs(np.diff(V, axis=0)) <= SPEC.max_acceleration * dt * k * (1 + 1e-6))
    return P, V, A


def test_streams_jerk_limited_setpoints_tracks_then_watchdog_stops(ready):
    driver, transport = ready()
    obs = driver.reset(TEST_HOME)
    assert transport.connects == 1
    np.testing.assert_allclose(obs.motor, TEST_HOME, atol=1e-12)  # offsets undone on the way in
    limits = limits_from_spec(SPEC, driver.control_period)
    goal = TEST_HOME + 0.1 * (SPEC.upper - TEST_HOME)
    target = TEST_HOME.copy()
    t_cmd = []
    for _ in range(12):
        target = target + np.clip(goal - target, -0.25 * limits.max_step, 0.25 * limits.max_step)
        t0 = time.perf_counter()
        res = driver.command(target)
        t_cmd.append(time.perf_counter() - t0)
        assert not res.refused and not res.clipped.any()
        time.sleep(driver.control_period)
    assert max(t_cmd) < driver.control_period / 2, "command() must not block on motion"
    for _ in range(15):  # hold the last target while the slower DoF (base, torso) settle
        driver.command(target)
        time.sleep(driver.control_period)
    np.testing.assert_allclose(driver.observe().motor, target, atol=0.01)
    res = driver.command(np.full(13, np.nan))
    assert res.refused
    np.testing.assert_array_equal(res.applied, target)  # refused: the last target is held
    # stop commanding: within two periods + braking, the watchdog brings the stream to rest
    deadline = time.monotonic() + 3.0
    while not driver.servo.stopped and time.monotonic() < deadline:
        time.sleep(0.01)
    assert driver.servo.stopped
    time.sleep(3 * driver.servo.servo_period)
    P, V, A = _check_stream_limits(driver, transport)
    assert np.abs(V).max() > 0.05 * SPEC.max_velocity.min(), "the stream should have moved"
    np.testing.assert_allclose(V[-1], 0.0, atol=1e-9)
    # setpoints are raw: calibrated minus the joint offsets; the robot ended near the last target
    np.testing.assert_allclose(P[-1] + np.array([OFFSETS.get(n, 0.0) for n in SPEC.names]), driver.observe().motor)
    np.testing.assert_allclose(driver.observe().motor, target, atol=0.01)
    assert driver.fault is None


def test_reset_ramps_from_where_the_robot_is_to_home(ready):
    start = TEST_HOME.copy()
    start[0] += 0.1
    start[9] -= 0.05
    driver, transport = ready(start=start)
    obs = driver.reset(TEST_HOME)
    assert np.all(np.abs(obs.motor - TEST_HOME) <= driver.config.reset_tolerance)
    P, _, _ = _check_stream_limits(driver, transport)
    off = np.array([OFFSETS.get(n, 0.0) for n in SPEC.names])
    assert P[0, 0] + off[0] > TEST_HOME[0] + 0.09  # the stream started where the robot was, not at home


def test_stalled_stream_faults_and_stops_the_hardware(ready):
    driver, transport = ready(stall_s=0.8)  # stream_timeout_s = 0.5
    driver.reset(TEST_HOME)
    deadline = time.monotonic() + 3.0
    while driver.fault is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert driver.fault is not None and "stalled" in driver.fault
    assert transport.stops >= 1
    with pytest.raises(HardwareFault, match="stalled"):
        driver.command(TEST_HOME)
    with pytest.raises(HardwareFault):
        driver.observe()
    transport.stall_s = 0.0
    driver.reset(TEST_HOME)  # recovers
    assert driver.fault is None
    driver.command(TEST_HOME)


def test_transport_error_faults(ready):
    driver, transport = ready(fail_after=40)
    with pytest.raises(HardwareFault, match="send_setpoint failed: ConnectionError: link dropped"):
        driver.reset(TEST_HOME)
        for _ in range(50):
            driver.command(TEST_HOME)
            time.sleep(driver.control_period)
    assert transport.stops >= 1


def test_hardware_estop_faults_until_reset(ready):
    driver, transport = ready()
    driver.reset(TEST_HOME)
    transport.estop = True
    with pytest.raises(HardwareFault, match="emergency stop"):
        driver.observe()
    assert transport.stops >= 1
    with pytest.raises(HardwareFault):
        driver.command(TEST_HOME)
    with pytest.raises(HardwareFault, match="emergency stop"):
        driver.reset(TEST_HOME)  # still engaged
    transport.estop = False
    driver.reset(TEST_HOME)
    driver.command(TEST_HOME)


def test_software_emergency_stop_and_close(ready):
    driver, transport = ready()
    driver.reset(TEST_HOME)
    driver.emergency_stop("operator pressed stop")
    with pytest.raises(HardwareFault, match="operator pressed stop"):
        driver.command(TEST_HOME)
    driver.close()
    driver.close()
    assert transport.closes == 1 and transport.stops >= 2
    with pytest.raises(RuntimeError, match="closed"):
        driver.reset(TEST_HOME)


def test_close_brakes_to_rest_first(ready):
    driver, transport = ready()
    driver.reset(TEST_HOME)
    limits = limits_from_spec(SPEC, driver.control_period)
    target = TEST_HOME.copy()
    for _ in range(4):
        target = target + 0.5 * limits.max_step
        driver.command(target)
        time.sleep(driver.control_period)
    driver.close()
    _, V, _ = _check_stream_limits(driver, transport)
    np.testing.assert_allclose(V[-1], 0.0, atol=1e-9)
    assert transport.stops == 1 and transport.closes == 1


class TwistTransport(MemoryTransport):
    """A base that takes velocity commands: records every twist next to the setpoint it follows."""

    base_velocity_command = True

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.twists = []

    def send_base_twist(self, twist):
        with self.lock:
            self.twists.append((len(self.sent), np.array(twist, dtype=np.float64)))


def test_a_velocity_commanded_base_gets_the_servo_base_velocity_in_the_robot_frame(tmp_path):
    from robot_hal.odometry import base_twist

    write_calibration(tmp_path)
    transport = TwistTransport(raw(TEST_HOME))
    driver = RealRobotDriver.from_config(write_config(tmp_path, READY), spec=SPEC, transport=transport)
    try:
        driver.reset(TEST_HOME)
        limits = limits_from_spec(SPEC, driver.control_period)
        target, yaw = TEST_HOME.copy(), TEST_HOME[11]
        for _ in range(10):   # drive straight ahead along the base's heading
            step = 0.5 * limits.max_step[9]
            target = target.copy()
            target[9] += step * np.cos(yaw)
            target[10] += step * np.sin(yaw)
            driver.command(target)
            time.sleep(driver.control_period)
    finally:
        driver.close()
    P, V, _ = transport.arrays()
    assert len(transport.twists) >= len(P) - 1 and transport.twists
    off = np.array([OFFSETS.get(n, 0.0) for n in SPEC.names])
    for k, twist in transport.twists:
        np.testing.assert_allclose(twist, base_twist(P[k - 1, 9:12] + off[9:12], V[k - 1, 9:12]), atol=1e-12)
    moving = [tw for _, tw in transport.twists if abs(tw[0]) > 1e-3]
    assert moving and all(tw[0] > 0 and abs(tw[1]) < 1e-6 * max(1.0, tw[0]) + 1e-9 for tw in moving)
    # the same rule at any heading: forward motion in the world is +vx in the robot frame
    np.testing.assert_allclose(base_twist([0, 0, np.pi / 2], [0, 0.3, 0.1]), [0.3, 0, 0.1], atol=1e-12)
    np.testing.assert_allclose(base_twist([0, 0, 0.0], [0, 0.3, 0]), [0, 0.3, 0], atol=1e-12)


def test_a_pose_commanded_transport_is_never_sent_a_twist():
    with pytest.raises(NotImplementedError, match="commands the base by pose"):
        MemoryTransport(raw(TEST_HOME)).send_base_twist(np.zeros(3))
