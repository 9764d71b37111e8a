"""RealRobotDriver over ZeroMQ to a robot server (robot_hal.zmq_transport / zmq_server), on the loopback.

Each fault test ends in a safe state (the server holding, the driver faulted) with a one-line error,
and every wait is bounded (socket timeouts of 0.3-0.5 s, subprocess timeouts). The robot behind the
server is the in-memory FakeRobot (tests/robot_hal/fake_robot.py) with a `hold()` hook.
"""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

zmq = pytest.importorskip("zmq")

sys.path.insert(0, str(Path(__file__).parent))

from fake_robot import TEST_HOME  # noqa: E402
from zmq_helpers import SPEC, HoldingFakeRobot, make_driver, spawn_server  # noqa: E402

from robot_hal.protocol import VERSION, encode, pack_vec  # noqa: E402
from robot_hal.real_driver import HardwareFault, RealRobotDriver  # noqa: E402
from robot_hal.zmq_keys import SecurityError, is_loopback, make_keys  # noqa: E402
from robot_hal.zmq_server import RobotServer  # noqa: E402

PERIOD = 0.1


@pytest.fixture
def server():
    servers = []

    def make(backend=None, **kw):
        s = RobotServer(backend or HoldingFakeRobot(), bind=kw.pop("bind", "tcp://127.0.0.1:*"), **kw)
        s.start()
        servers.append(s)
        return s

    yield make
    for s in servers:
        s.shutdown()


def _step(driver, k: int, dq: float = 0.004):
    target = TEST_HOME.copy()
    target[0] += dq * k
    return driver.command(target)


def _run(driver, steps: int, start: int = 0):
    """Paced like robot_hal.loop with realtime=True: command, sleep out the period, observe."""
    obs = None
    for k in range(start, start + steps):
        t0 = time.monotonic()
        _step(driver, k)
        time.sleep(max(0.0, PERIOD - (time.monotonic() - t0)))
        obs = driver.observe()
    return obs


def _one_line(e: BaseException) -> str:
    text = str(e)
    assert "\n" not in text and text, text
    return text


def _wait(cond, timeout: float = 3.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.01)
    return cond()


# ------------------------------------------------------------------------------ the normal path
def test_closed_loop_over_the_link_tracks_targets_and_counts_nothing_bad(tmp_path, server):
    s = server()
    driver = make_driver(tmp_path, s.address, timeout_s=0.5)
    obs = driver.reset()
    assert np.allclose(obs.motor, TEST_HOME) and obs.left.shape == (128, 256, 3)
    obs = _run(driver, 15)
    assert obs.motor[0] == pytest.approx(TEST_HOME[0] + 0.004 * 14, abs=0.01)
    st = driver.transport.stats
    assert st["timeouts"] == 0 and st["rejected"] == 0 and len(st["observe_rtt_s"]) >= 16
    assert s.stats["targets"] == 15 and s.stats["lost"] == 0 and not s.stats["rejected"]
    # the server applied each target on arrival: no command waited for the server's next period
    assert np.median(s.stats["apply_latency_s"]) < 0.05
    driver.close()
    assert _wait(lambda: s.holding)


def test_jpeg_images_cross_the_link(tmp_path, server):
    s = server()
    driver = make_driver(tmp_path, s.address, extra_transport='images = "jpeg"\njpeg_quality = 80')
    obs = driver.reset()
    raw = s.backend.observe()
    assert obs.left.shape == (128, 256, 3) and np.abs(obs.left.astype(int) - raw.left).mean() < 6
    assert driver.transport.stats["obs_bytes"][-1] < raw.left.nbytes
    driver.close()


# ------------------------------------------------------------------------------ watchdog
def test_silent_client_server_holds_within_two_control_periods(tmp_path, server):
    s = server()
    driver = make_driver(tmp_path, s.address)
    driver.reset()
    _run(driver, 5)
    t_last = time.monotonic()
    assert _wait(lambda: s.holding, timeout=1.0)
    assert len(s.hold_events) == 1
    when, since_fresh = s.hold_events[0]
    # never before two periods; the exact deadline is tested on a manual clock (test_timing.py), the
    # wall clock's figures are a benchmark (benchmarks/bench_loop_timing.py): a loaded machine may be late here
    assert since_fresh >= 2 * PERIOD, since_fresh
    assert when - t_last <= 1.0
    assert s.backend.holds == 1
    # the robot comes to rest and stays there while the server keeps the time running
    assert _wait(lambda: s.backend.servo.stopped, timeout=2.0)
    time.sleep(0.3)
    assert np.all(s.backend.observe().arm_velocity == 0.0)
    driver.close()


CLIENT_SCRIPT = """
import sys, time
sys.path.insert(0, {tests!r})
from pathlib import Path
from zmq_helpers import make_driver
from fake_robot import TEST_HOME
d = make_driver(Path({folder!r}), {address!r})
d.reset()
k = 0
while True:
    t = TEST_HOME.copy(); t[0] += 0.004 * k; k += 1
    d.command(t)
    print(k, flush=True)
    time.sleep(0.1)
    d.observe()
"""


def test_client_killed_mid_episode_server_holds_within_two_periods(tmp_path, server):
    s = server()
    code = CLIENT_SCRIPT.format(tests=str(Path(__file__).parent), folder=str(tmp_path), address=s.address)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert _wait(lambda: s.stats["targets"] >= 8, timeout=90.0), proc.stderr.read() if proc.poll() else ""
        assert not s.holding
        proc.kill()
        proc.wait(timeout=10)
        t_kill = time.monotonic()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert _wait(lambda: s.holding, timeout=1.0)
    when, since_fresh = s.hold_events[-1]
    assert since_fresh >= 2 * PERIOD and when - t_kill <= 1.0  # exact deadline: test_timing.py
    assert _wait(lambda: s.backend.servo.stopped, timeout=2.0)


# ------------------------------------------------------------------------------ server faults
def test_server_killed_mid_episode_driver_faults_in_one_line(tmp_path):
    proc, address = spawn_server()
    try:
        driver = make_driver(tmp_path, address, timeout_s=0.3)
        driver.reset()
        _run(driver, 5)
        proc.kill()
        proc.wait(timeout=10)
        t0 = time.monotonic()
        with pytest.raises(HardwareFault) as e:
            _run(driver, 5, start=5)
        assert time.monotonic() - t0 < 0.3 + 3 * PERIOD
        assert any(w in _one_line(e.value) for w in ("did not answer", "not connected", "no connection", "did not acknowledge"))
        assert driver.fault is not None
        with pytest.raises(HardwareFault, match="call reset"):
            driver.command(TEST_HOME)
        driver.close()
    finally:
        if proc.poll() is None:
            proc.kill()


def test_reconnect_after_server_restart(tmp_path):
    proc, address = spawn_server()
    try:
        driver = make_driver(tmp_path, address, timeout_s=0.3)
        driver.reset()
        _run(driver, 3)
        proc.kill()
        proc.wait(timeout=10)
        with pytest.raises(HardwareFault):
            _run(driver, 3, start=3)
        proc, address2 = spawn_server(bind=address)  # same port, a fresh robot server
        assert address2 == address
        obs = driver.reset()
        assert driver.fault is None and np.allclose(obs.motor, TEST_HOME)
        obs = _run(driver, 4)
        assert obs.motor[0] > TEST_HOME[0]
        driver.close()
    finally:
        if proc.poll() is None:
            proc.kill()


class StallingRobot(HoldingFakeRobot):
    """Stalls (like a hung robot computer) for `stall_s` in its `at`-th command."""

    def __init__(self, at: int, stall_s: float):
        super().__init__()
        self.at, self.stall_s = at, stall_s

    def command(self, target):
        if len(self.commands) == self.at:
            time.sleep(self.stall_s)
        return super().command(target)


def test_stalled_server_times_out_then_recovers_on_reset(tmp_path, server):
    s = server(StallingRobot(at=4, stall_s=0.8))
    driver = make_driver(tmp_path, s.address, timeout_s=0.3)
    driver.reset()
    with pytest.raises(HardwareFault) as e:
        _run(driver, 8)
    assert "within timeout_s=0.3" in _one_line(e.value)
    time.sleep(0.8)  # the stall ends; the late reply is dropped as stale
    obs = driver.reset()
    assert driver.fault is None and obs is not None
    assert driver.transport.stats["stale_replies"] >= 1
    driver.close()


# ------------------------------------------------------------------------------ lost, reordered, bad messages
def _raw_client(address: str):
    ctx = zmq.Context.instance()
    sock = ctx.socket(zmq.DEALER)
    sock.linger = 0
    sock.connect(address)
    return sock


def _reply(sock, timeout: float = 1.0):
    from robot_hal.protocol import decode

    assert sock.poll(timeout * 1e3), "no reply"
    return decode(sock.recv(), "server")


def test_lost_and_reordered_targets_are_counted_and_the_newest_wins(tmp_path, server):
    s = server()
    driver = make_driver(tmp_path, s.address)
    driver.reset()
    _run(driver, 3)
    tr = driver.transport
    tr._n += 2  # two targets lost on the way
    _run(driver, 2, start=3)
    assert s.stats["lost"] == 2
    # a late duplicate of an old target (reordered) is rejected; the robot keeps the newer one
    applied_before = s.backend._applied.copy()
    tr._sock.send(encode("target", 999, x=pack_vec(TEST_HOME + 0.3), epoch=tr.epoch, n=2))
    assert _wait(lambda: s.stats["rejected"]["stale"] == 1)
    assert np.array_equal(s.backend._applied, applied_before)
    # a target from before the last reset (older epoch) is rejected too
    tr._sock.send(encode("target", 1000, x=pack_vec(TEST_HOME), epoch=tr.epoch - 1, n=10_000))
    assert _wait(lambda: s.stats["rejected"]["stale"] == 2)
    obs = _run(driver, 2, start=8)
    assert obs.motor[0] == pytest.approx(TEST_HOME[0] + 0.004 * 9, abs=0.01)
    driver.close()


def test_malformed_oversized_wrong_version_rejected_counted_and_server_keeps_serving(tmp_path, server):
    s = server()
    driver = make_driver(tmp_path, s.address)
    driver.reset()
    raw = _raw_client(s.address)
    bad = {
        "malformed": b"\xc1garbage",
        "oversized": b"\x00" * (s.max_frame_bytes + 10),
        "version": encode("observe", 1, images="raw", quality=90).replace(b"\xa1v\x01", b"\xa1v\x07"),
        "kind": encode("launch", 2),
        "field": encode("target", 3, x=b"short", epoch=1, n=1),
    }
    for code, frame in bad.items():
        raw.send(frame)
        msg = _reply(raw)
        assert msg["k"] == "error" and msg["code"] == code, (code, msg)
        assert "\n" not in msg["reason"]
    raw.send_multipart([b"two", b"frames"])
    assert _reply(raw)["code"] == "malformed"
    # a stranger's well-formed target is refused: another client controls the robot
    raw.send(encode("target", 9, x=pack_vec(TEST_HOME), epoch=s.epoch, n=99))
    assert _reply(raw)["code"] == "foreign"
    counts = s.stats["rejected"]
    assert (counts["malformed"], counts["oversized"], counts["version"], counts["kind"], counts["field"],
            counts["foreign"]) == (2, 1, 1, 1, 1, 1)
    obs = _run(driver, 3)  # the controlling client was never disturbed
    assert obs.motor[0] > TEST_HOME[0] and driver.fault is None
    raw.close()
    driver.close()


def test_version_byte_patch_really_changed_the_version():
    frame = encode("observe", 1, images="raw", quality=90).replace(b"\xa1v\x01", b"\xa1v\x07")
    import msgpack

    assert msgpack.unpackb(frame)["v"] == 7 != VERSION


# ------------------------------------------------------------------------------ e-stop
def test_hardware_estop_faults_the_driver_and_blocks_reset_until_released(tmp_path, server):
    s = server()
    driver = make_driver(tmp_path, s.address)
    driver.reset()
    _run(driver, 3)
    s.engage_estop("e-stop button pressed")
    assert _wait(lambda: s.estop is not None and s.holding)
    with pytest.raises(HardwareFault, match="emergency stop") as e:
        _run(driver, 2, start=3)
    _one_line(e.value)
    with pytest.raises(HardwareFault, match="release the e-stop") as e:
        driver.reset()
    _one_line(e.value)
    assert s.backend.holds >= 1
    s.release_estop()
    assert _wait(lambda: s.estop is None)
    driver.reset()
    _run(driver, 2)
    driver.close()


def test_software_emergency_stop_holds_the_robot_and_rejects_targets(tmp_path, server):
    s = server()
    driver = make_driver(tmp_path, s.address)
    driver.reset()
    _run(driver, 3)
    driver.emergency_stop("operator pressed stop")
    assert _wait(lambda: s.stopped is not None and s.holding)
    with pytest.raises(HardwareFault, match="operator pressed stop"):
        driver.command(TEST_HOME)
    # a target that still gets through (another process, a stale queue) is refused by the robot
    tr = driver.transport
    tr._sock.send(encode("target", 5000, x=pack_vec(TEST_HOME), epoch=tr.epoch, n=tr._n + 1))
    assert _wait(lambda: s.stats["rejected"]["stopped"] == 1)
    driver.reset()
    _run(driver, 2)
    assert s.stopped is None
    driver.close()


# ------------------------------------------------------------------------------ security
def test_loopback_detection():
    assert is_loopback("tcp://127.0.0.1:5555") and is_loopback("tcp://localhost:1") and is_loopback("ipc:///tmp/x")
    assert is_loopback("tcp://[::1]:5555")
    assert not is_loopback("tcp://0.0.0.0:5555") and not is_loopback("tcp://10.0.0.2:5555")
    assert not is_loopback("tcp://*:5555") and not is_loopback("tcp://robot.lab:5555")


def test_off_loopback_without_keys_is_refused_on_both_sides(tmp_path):
    with pytest.raises(SecurityError, match="without authentication") as e:
        RobotServer(HoldingFakeRobot(), bind="tcp://0.0.0.0:*")
    _one_line(e.value)
    with pytest.raises(SecurityError, match="off loopback") as e:
        make_driver(tmp_path, "tcp://10.0.0.2:5555")
    _one_line(e.value)


def test_curve_server_refuses_unauthenticated_and_unauthorized_clients(tmp_path, server):
    keys = make_keys(tmp_path / "keys")
    stranger = make_keys(tmp_path / "stranger")  # valid keys, but not in the server's authorized/ folder
    s = server(keys=keys)
    assert s.secure
    # no keys at all: the handshake never completes, the request times out
    (tmp_path / "a").mkdir()
    plain = make_driver(tmp_path / "a", s.address, timeout_s=0.3, reset_timeout_s=0.5)
    with pytest.raises(HardwareFault, match="no connection.*refuses clients without an authorized key") as e:
        plain.reset()
    _one_line(e.value)
    plain.close()
    # a key the server does not know: refused by the authenticator
    (tmp_path / "b").mkdir()
    wrong = make_driver(tmp_path / "b", s.address, timeout_s=0.3, reset_timeout_s=0.5, extra_transport=(
        f'server_key = "{keys / "server.key"}"\nclient_key = "{stranger / "client.key_secret"}"'))
    with pytest.raises(HardwareFault, match="no connection.*authorized key"):
        wrong.reset()
    wrong.close()
    assert s.stats["received"] == 0  # nothing from either reached the robot
    # the authorized client works
    (tmp_path / "c").mkdir()
    good = make_driver(tmp_path / "c", s.address, extra_transport=(
        f'server_key = "{keys / "server.key"}"\nclient_key = "{keys / "client.key_secret"}"'))
    good.reset()
    obs = _run(good, 2)
    assert obs.motor[0] > TEST_HOME[0]
    good.close()


def test_driver_config_for_zmq_needs_only_an_address(tmp_path):
    from zmq_helpers import write_robot_config

    cfg = write_robot_config(tmp_path, "")
    driver = RealRobotDriver.from_config(cfg, spec=SPEC)
    assert driver.transport is None
    assert driver.missing() == ["transport.address is empty — set the zmq address of the robot"]
