"""A perfect robot in memory behind the hardware driver's Transport, and the config and calibration
files of a ready driver: for tests/robot_hal/test_real_driver.py and the robot contract suite
(tests/robot_hal/test_contract.py), which run RealRobotDriver on it."""
from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np

from fake_robot import make_test_spec
from robot_hal.real_driver import JointState, RealRobotDriver, Transport

SPEC = make_test_spec()
OFFSETS = {"arm_j1": 0.01, "base_x": -0.002}


class MemoryTransport(Transport):
    """A perfect robot in memory: the joint state is the last setpoint received (raw units)."""

    def __init__(self, start_raw: np.ndarray, *, stall_s: float = 0.0, fail_after: int | None = None):
        self.lock = threading.Lock()
        self.position = np.array(start_raw, dtype=np.float64)
        self.velocity = np.zeros(13)
        self.sent: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []
        self.estop = False
        self.stall_s, self.fail_after = stall_s, fail_after
        self.connects = self.stops = self.closes = 0

    def connect(self):
        self.connects += 1

    def read_joint_state(self):
        with self.lock:
            return JointState(self.position.copy(), self.velocity.copy(), estop=self.estop)

    def read_stereo_images(self):
        h, w = SPEC.camera_height, SPEC.camera_width
        img = np.zeros((h, w, 3), np.uint8)
        img[..., 0] = np.arange(w, dtype=np.uint8)[None, :]
        return img, img[:, ::-1].copy()

    def send_setpoint(self, position, velocity, acceleration):
        if self.stall_s and len(self.sent) == 20:
            time.sleep(self.stall_s)
        if self.fail_after is not None and len(self.sent) >= self.fail_after:
            raise ConnectionError("link dropped")
        with self.lock:
            self.sent.append((time.monotonic(), position.copy(), velocity.copy(), acceleration.copy()))
            self.position, self.velocity = position.copy(), velocity.copy()

    def stop(self):
        self.stops += 1

    def close(self):
        self.closes += 1

    def arrays(self):
        with self.lock:
            return tuple(np.array([s[k] for s in self.sent]) for k in (1, 2, 3))


CAMERA = """
width = 256
height = 128
K = [[200.0, 0.0, 128.0], [0.0, 200.0, 64.0], [0.0, 0.0, 1.0]]
distortion = [0.01, -0.002, 0.0, 0.0, 0.0]
T_base_camera = [[1.0, 0.0, 0.0, 0.2], [0.0, 1.0, 0.0, {y}], [0.0, 0.0, 1.0, 1.1], [0.0, 0.0, 0.0, 1.0]]
"""


def write_calibration(folder: Path, extra: str = "", offsets: dict = OFFSETS, camera: str = CAMERA) -> Path:
    text = "format = 1\n[cameras.left]" + camera.format(y=0.06) + "[cameras.right]" + camera.format(y=-0.06)
    text += "[joint_offsets]\n" + "".join(f"{k} = {v}\n" for k, v in offsets.items()) + extra
    path = folder / "calibration.toml"
    path.write_text(text)
    return path


def write_config(folder: Path, body: str) -> Path:
    path = folder / "robot.toml"
    path.write_text(body)
    return path


READY = """
calibration = "calibration.toml"
control_rate_hz = 20.0
servo_rate_hz = 240.0
stream_timeout_s = 0.5
reset_timeout_s = 10.0
[transport]
kind = "tcp"
address = "10.0.0.2:5000"
"""


def raw(calibrated: np.ndarray) -> np.ndarray:
    off = np.array([OFFSETS.get(n, 0.0) for n in SPEC.names])
    return calibrated - off


def ready_driver(folder: Path, start_calibrated: np.ndarray, **kw) -> tuple[RealRobotDriver, MemoryTransport]:
    """A configured driver (READY, 20 Hz) on a MemoryTransport whose joints start at `start_calibrated`."""
    write_calibration(folder)
    t = MemoryTransport(raw(start_calibrated), **kw)
    return RealRobotDriver.from_config(write_config(folder, READY), spec=SPEC, transport=t), t
