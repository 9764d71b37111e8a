"""Test-only helpers for the ZeroMQ link: a holding FakeRobot, configs, calibration and a server process.

    server = RobotServer(HoldingFakeRobot(), bind="tcp://127.0.0.1:*"); server.start()
    driver = make_driver(tmp_path, server.address)        # RealRobotDriver over ZmqTransport
    proc, address = spawn_server(tmp_path)                  # a server in its own process (kill tests)
"""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

from fake_robot import FakeRobot, make_test_spec  # noqa: E402

from robot_hal.real_driver import RealRobotDriver  # noqa: E402

SPEC = make_test_spec()
ROOT = Path(__file__).resolve().parents[2]
CAMERA = """
width = 256
height = 128
K = [[128.0, 0.0, 127.5], [0.0, 128.0, 63.5], [0.0, 0.0, 1.0]]
distortion = [0.0, 0.0, 0.0, 0.0, 0.0]
T_base_camera = [[1.0, 0.0, 0.0, 0.2], [0.0, 1.0, 0.0, {y}], [0.0, 0.0, 1.0, 1.1], [0.0, 0.0, 0.0, 1.0]]
"""


class HoldingFakeRobot(FakeRobot):
    """FakeRobot with the optional `hold()` hook of robot_hal.zmq_server (brake to rest now)."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.holds = 0
        self.commands: list = []  # (monotonic time, target or None) per command

    def hold(self):
        self.holds += 1
        self.servo.stop()

    def command(self, target):
        self.commands.append((time.monotonic(), None if target is None else np.array(target)))
        return super().command(target)


def write_robot_config(folder: Path, address: str, extra_transport: str = "", timeout_s: float = 0.5,
                       control_rate_hz: float = 10.0, reset_timeout_s: float = 5.0) -> Path:
    cal = folder / "calibration.toml"
    cal.write_text("format = 1\n[cameras.left]" + CAMERA.format(y=0.06) + "[cameras.right]" + CAMERA.format(y=-0.06))
    path = folder / "robot.toml"
    path.write_text(f"""
calibration = "calibration.toml"
control_rate_hz = {control_rate_hz}
servo_rate_hz = 240.0
reset_timeout_s = {reset_timeout_s}
[transport]
kind = "zmq"
address = "{address}"
timeout_s = {timeout_s}
{extra_transport}
""")
    return path


def make_driver(folder: Path, address: str, **kw) -> RealRobotDriver:
    return RealRobotDriver.from_config(write_robot_config(folder, address, **kw), spec=SPEC)


SERVER_SCRIPT = """
import sys
sys.path.insert(0, {tests!r})
from zmq_helpers import HoldingFakeRobot
from robot_hal.zmq_server import RobotServer
server = RobotServer(HoldingFakeRobot(), bind={bind!r})
print(server.address, flush=True)
server.serve(duration={duration})
"""


def spawn_server(bind: str = "tcp://127.0.0.1:*", duration: float = 60.0) -> tuple[subprocess.Popen, str]:
    """A FakeRobot server in its own process; returns (process, bound address). Kill it when done."""
    code = SERVER_SCRIPT.format(tests=str(Path(__file__).parent), bind=bind, duration=duration)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=str(ROOT))
    line = _readline(proc, timeout=90.0)  # generous: CI machines may be busy
    if not line.startswith("tcp://"):
        proc.kill()
        raise RuntimeError(f"server process did not start: {line!r} {proc.stderr.read() if proc.poll() is not None else ''}")
    return proc, line.strip()


def _readline(proc: subprocess.Popen, timeout: float) -> str:
    import select

    ready, _, _ = select.select([proc.stdout], [], [], timeout)
    return proc.stdout.readline() if ready else ""
