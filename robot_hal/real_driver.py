"""The hardware backend: `RealRobotDriver`, the same `RobotInterface` as the twin, over a `Transport`.

    driver = RealRobotDriver.from_config("configs/real_robot.toml")   # typed, validated config
    obs = driver.reset()            # raises HardwareNotConfigured (listing what is missing) until a
                                    # transport and a calibration file are configured
    res = driver.command(target)    # safety -> pending target; returns at once (time runs by itself)
    driver.close()

Pipeline: `command` runs `robot_hal.safety.apply_safety` against the last applied target and hands
the result to a background thread that steps a `robot_hal.servo.RuckigServo` at servo_rate_hz on
the monotonic clock and streams each jerk-limited setpoint to `Transport.send_setpoint`. Joint
offsets from the calibration file map between hardware readings and the model's units:
calibrated = raw + offset (observe) and raw = calibrated - offset (setpoints).

Safety layers (docs/hardware.md has the full story):
  * per command: non-finite targets refused (the robot holds the last target), joint-range and
    per-period step clipping, reported in the CommandResult;
  * servo watchdog: no target for two control periods -> brake to rest and hold. When the stream
    thread wakes late it advances the servo by every tick that is due, so servo time — and with it
    the watchdog — follows the wall clock;
  * stream watchdog: a servo tick later than `stream_timeout_s` (a stalled process) or a transport
    error -> fault: `Transport.stop()` (hardware hold/brake), the stream ends, and every later call
    raises HardwareFault until `reset()`;
  * e-stop: `JointState.estop` read back from the hardware, or `emergency_stop()` -> the same fault.

No real transport ships here: "ros2" and "tcp" are integration points filled by
`register_transport(kind, factory)`; tests drive the streaming logic with an in-memory transport.
Shapes: (D,) float64 motor vectors, D = 13, motor order of robot_hal.interface; images (H, W, 3) uint8.
"""
from __future__ import annotations

import abc
import dataclasses
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]
import numpy as np

from robot_hal.interface import (
    ARM_SLICE,
    BASE_SLICE,
    CommandResult,
    Observation,
    RobotInterface,
    RobotSpec,
)
from robot_hal.safety import SafetyLimits, apply_safety, limits_from_spec
from robot_hal.servo import RuckigServo, Setpoint

RESET_STEP_FRACTION = 0.5  # reset() ramps toward home at half the per-period step limit


# ====================================================================== configuration
TRANSPORT_KINDS = ("none", "ros2", "tcp")


class ConfigError(ValueError):
    """A robot config or calibration file is missing, malformed, or has an unknown/mistyped key."""


@dataclass(frozen=True)
class TransportConfig:
    kind: str = "none"  # one of TRANSPORT_KINDS; "none" = not configured
    address: str = ""  # "host:port" for tcp, the node namespace for ros2
    timeout_s: float = 1.0  # connect/read timeout a transport implementation should honour


@dataclass(frozen=True)
class CameraConfig:
    left: int | str = 0  # device id or path of the left camera
    right: int | str = 1


@dataclass(frozen=True)
class RealRobotConfig:
    """A robot config TOML (configs/real_robot.example.toml). Paths are resolved against the file's folder."""

    urdf: Path | None = None  # None: robot_hal.urdf_spec.DEFAULT_URDF
    calibration: Path | None = None  # None: not configured (the driver refuses to move)
    control_rate_hz: float = 10.0
    servo_rate_hz: float = 240.0
    stream_timeout_s: float = 0.05  # a servo tick later than this -> fault + Transport.stop()
    reset_timeout_s: float = 30.0  # reset() must reach home within this
    reset_tolerance: float = 0.01  # |measured - home| per DoF [rad|m] that counts as "at home"
    transport: TransportConfig = TransportConfig()
    cameras: CameraConfig = CameraConfig()
    source: Path | None = None  # the file this was loaded from


_NUM = (int, float)
_CONFIG_KEYS: dict[str, tuple[Any, Any]] = {
    "urdf": (str, None),
    "calibration": (str, None),
    "control_rate_hz": (_NUM, 10.0),
    "servo_rate_hz": (_NUM, 240.0),
    "stream_timeout_s": (_NUM, 0.05),
    "reset_timeout_s": (_NUM, 30.0),
    "reset_tolerance": (_NUM, 0.01),
    "transport": (dict, {}),
    "cameras": (dict, {}),
}
_TRANSPORT_KEYS = {"kind": (str, "none"), "address": (str, ""), "timeout_s": (_NUM, 1.0)}
_CAMERA_KEYS = {"left": ((int, str), 0), "right": ((int, str), 1)}


def _type_name(types: Any) -> str:
    names = {int: "integer", float: "float", str: "string", dict: "table", list: "array"}
    types = types if isinstance(types, tuple) else (types,)
    if types == _NUM:
        return "number"
    return " or ".join(names.get(t, t.__name__) for t in types)


def _read_toml(path: Path, what: str) -> dict:
    if not path.is_file():
        raise ConfigError(f"{what} {path} does not exist")
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as e:
        raise ConfigError(f"{what} {path} cannot be read: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise ConfigError(f"{what} {path} is not UTF-8 text (byte offset {e.start}); save it as UTF-8") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{what} {path} is not valid TOML: {e}") from e


def _take(table: dict, schema: dict[str, tuple[Any, Any]], file: Path, prefix: str = "") -> dict:
    """Check keys and types of one TOML table against schema {key: (types, default)}; fill defaults."""
    unknown = sorted(set(table) - set(schema))
    if unknown:
        raise ConfigError(
            f"{file}: unknown key {prefix + unknown[0]!r}; allowed keys"
            f"{' in [' + prefix[:-1] + ']' if prefix else ''}: {', '.join(sorted(schema))}"
        )
    out = {}
    for key, (types, default) in schema.items():
        if key not in table:
            out[key] = default
            continue
        value = table[key]
        ok = isinstance(value, types) and not (isinstance(value, bool) and bool not in (types if isinstance(types, tuple) else (types,)))
        if not ok:
            raise ConfigError(
                f"{file}: key {prefix + key!r} must be a {_type_name(types)}, got {type(value).__name__} {value!r}"
            )
        if types == _NUM and not -1e300 < value < 1e300:  # NaN, inf, or an integer too large for a float
            raise ConfigError(f"{file}: key {prefix + key!r} must be a finite number, got {value!r}")
        out[key] = float(value) if types == _NUM else value
    return out


def load_config(path: str | Path) -> RealRobotConfig:
    """Read and validate a robot config TOML; every error names the file and the key."""
    path = Path(path)
    raw = _take(_read_toml(path, "robot config"), _CONFIG_KEYS, path)
    tr = _take(raw.pop("transport"), _TRANSPORT_KEYS, path, "transport.")
    cams = _take(raw.pop("cameras"), _CAMERA_KEYS, path, "cameras.")
    if tr["kind"] not in TRANSPORT_KINDS:
        raise ConfigError(f"{path}: key 'transport.kind' is {tr['kind']!r}; allowed values: {', '.join(TRANSPORT_KINDS)}")
    for key in ("control_rate_hz", "servo_rate_hz", "stream_timeout_s", "reset_timeout_s", "reset_tolerance"):
        if not raw[key] > 0:
            raise ConfigError(f"{path}: key {key!r} must be > 0, got {raw[key]}")
    ticks = raw["servo_rate_hz"] / raw["control_rate_hz"]
    if abs(ticks - round(ticks)) > 1e-6 * ticks or round(ticks) < 1:
        raise ConfigError(
            f"{path}: servo_rate_hz / control_rate_hz must be a whole number, got "
            f"{raw['servo_rate_hz']} / {raw['control_rate_hz']} = {ticks:.6g}"
        )
    for key in ("urdf", "calibration"):
        if raw[key] is not None:
            if raw[key] == "":
                raw[key] = None
                continue
            p = Path(raw[key]).expanduser()
            p = p if p.is_absolute() else (path.parent / p)
            if not p.is_file():
                raise ConfigError(f"{path}: key {key!r} points to {p}, which does not exist")
            raw[key] = p.resolve()
    return RealRobotConfig(**raw, transport=TransportConfig(**tr), cameras=CameraConfig(**cams), source=path)


@dataclass(frozen=True)
class CameraCalibration:
    """One eye: image size [px], intrinsics K (3, 3), distortion (4|5|8,) OpenCV order, and the
    extrinsics T_base_camera (4, 4): the camera pose in the robot base frame [m]."""

    width: int
    height: int
    K: np.ndarray
    distortion: np.ndarray
    T_base_camera: np.ndarray


@dataclass(frozen=True)
class Calibration:
    """A calibration file: both cameras and per-joint offsets {joint name: offset [rad|m]}."""

    left: CameraCalibration
    right: CameraCalibration
    joint_offsets: dict[str, float]

    def offsets_for(self, spec: RobotSpec, file: Path) -> np.ndarray:
        """(D,) offsets in motor order; unknown joint names are an error, absent ones are 0."""
        unknown = sorted(set(self.joint_offsets) - set(spec.names))
        if unknown:
            raise ConfigError(f"{file}: unknown joint {unknown[0]!r} in [joint_offsets]; allowed: {', '.join(spec.names)}")
        return np.array([self.joint_offsets.get(n, 0.0) for n in spec.names], dtype=np.float64)

    def check_cameras(self, spec: RobotSpec, file: Path) -> None:
        for eye, cam in (("left", self.left), ("right", self.right)):
            if (cam.width, cam.height) != (spec.camera_width, spec.camera_height):
                raise ConfigError(
                    f"{file}: cameras.{eye} is {cam.width}x{cam.height} px but the robot spec expects "
                    f"{spec.camera_width}x{spec.camera_height}"
                )


_CAL_KEYS = {"format": (int, 1), "cameras": (dict, None), "joint_offsets": (dict, {})}
_CAM_KEYS = {"width": (int, None), "height": (int, None), "K": (list, None), "distortion": (list, None), "T_base_camera": (list, None)}


def load_calibration(path: str | Path) -> Calibration:
    """Read and validate a calibration TOML (format 1, docs/hardware.md)."""
    path = Path(path)
    raw = _take(_read_toml(path, "calibration file"), _CAL_KEYS, path)
    if raw["format"] != 1:
        raise ConfigError(f"{path}: key 'format' is {raw['format']}; this driver reads format 1")
    if raw["cameras"] is None:
        raise ConfigError(f"{path}: missing table [cameras.left] / [cameras.right]")
    cams = _take(raw["cameras"], {"left": (dict, None), "right": (dict, None)}, path, "cameras.")
    eyes = {}
    for eye in ("left", "right"):
        if cams[eye] is None:
            raise ConfigError(f"{path}: missing table [cameras.{eye}]")
        c = _take(cams[eye], _CAM_KEYS, path, f"cameras.{eye}.")
        for key, value in c.items():
            if value is None:
                raise ConfigError(f"{path}: missing key 'cameras.{eye}.{key}'")
        eyes[eye] = CameraCalibration(
            width=c["width"],
            height=c["height"],
            K=_matrix(c["K"], (3, 3), path, f"cameras.{eye}.K"),
            distortion=_matrix(c["distortion"], None, path, f"cameras.{eye}.distortion"),
            T_base_camera=_matrix(c["T_base_camera"], (4, 4), path, f"cameras.{eye}.T_base_camera"),
        )
        cam, key = eyes[eye], f"cameras.{eye}"
        if cam.width <= 0 or cam.height <= 0:
            raise ConfigError(f"{path}: {key}.width/height must be > 0")
        if cam.distortion.ndim != 1 or cam.distortion.shape[0] not in (4, 5, 8):
            raise ConfigError(f"{path}: {key}.distortion must have 4, 5 or 8 entries, got shape {cam.distortion.shape}")
        if not (cam.K[0, 0] > 0 and cam.K[1, 1] > 0 and np.allclose(cam.K[2], [0, 0, 1])):
            raise ConfigError(f"{path}: {key}.K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0")
        R = cam.T_base_camera[:3, :3]
        if not (np.allclose(R @ R.T, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0 and np.allclose(cam.T_base_camera[3], [0, 0, 0, 1])):
            raise ConfigError(f"{path}: {key}.T_base_camera must be a rigid transform (orthonormal rotation, last row 0 0 0 1)")
    offsets = {}
    for name, value in raw["joint_offsets"].items():
        if isinstance(value, bool) or not isinstance(value, _NUM) or not -1e300 < value < 1e300:
            raise ConfigError(f"{path}: key 'joint_offsets.{name}' must be a finite number, got {type(value).__name__} {value!r}")
        offsets[name] = float(value)
    return Calibration(left=eyes["left"], right=eyes["right"], joint_offsets=offsets)


def _matrix(value: list, shape: tuple[int, int] | None, file: Path, key: str) -> np.ndarray:
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as e:
        raise ConfigError(f"{file}: key {key!r} must be an array of numbers: {e}") from e
    if shape is not None and a.shape != shape:
        raise ConfigError(f"{file}: key {key!r} must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{file}: key {key!r} has non-finite entries")
    a.setflags(write=False)
    return a



class HardwareNotConfigured(RuntimeError):
    """The driver has no transport and/or calibration yet; the message lists every missing item."""


class HardwareFault(RuntimeError):
    """The stream stopped for safety (e-stop, stalled stream, transport error); call reset() to resume."""


@dataclass
class JointState:
    """Raw hardware joint readings (before calibration offsets): position, velocity (D,) float64.
    estop: True while the hardware emergency stop is engaged."""

    position: np.ndarray
    velocity: np.ndarray
    estop: bool = False


class Transport(abc.ABC):
    """The link to one physical robot. Implement it once per middleware (ROS 2, a TCP protocol, ...).

    Threading: `send_setpoint` is called from the driver's stream thread at servo rate while
    `read_joint_state` / `read_stereo_images` are called from the control thread; `stop` may be
    called from either. Units are raw hardware units in motor order (see docs/hardware.md).
    """

    @abc.abstractmethod
    def connect(self) -> None:
        """Open the link and enable the actuators (blocking; raise on failure)."""

    @abc.abstractmethod
    def read_joint_state(self) -> JointState:
        """Latest joint positions/velocities (D,) in raw units, and the e-stop state."""

    @abc.abstractmethod
    def read_stereo_images(self) -> tuple[np.ndarray, np.ndarray]:
        """Latest (left, right) RGB images, each (H, W, 3) uint8, rectified, matching the spec's camera size."""

    @abc.abstractmethod
    def send_setpoint(self, position: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray) -> None:
        """Stream one servo setpoint (D,) each, raw units; must not block longer than a servo tick."""

    @abc.abstractmethod
    def stop(self) -> None:
        """Bring the hardware to a safe stop now (hold/brake), independent of the setpoint stream."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release the link (idempotent)."""


TransportFactory = Callable[[RealRobotConfig], Transport]
TRANSPORTS: dict[str, TransportFactory] = {}


def register_transport(kind: str, factory: TransportFactory) -> None:
    """Make `transport.kind = kind` in robot configs build its transport with `factory(config)`."""
    if kind not in TRANSPORT_KINDS or kind == "none":
        raise ValueError(f"transport kind must be one of {', '.join(k for k in TRANSPORT_KINDS if k != 'none')}, got {kind!r}")
    TRANSPORTS[kind] = factory


class RealRobotDriver(RobotInterface):
    """RobotInterface over a Transport: safety + RuckigServo streamed from a background thread."""

    def __init__(
        self,
        config: RealRobotConfig,
        *,
        spec: RobotSpec | None = None,
        transport: Transport | None = None,
    ) -> None:
        self.config = config
        if spec is None:
            from robot_hal.urdf_spec import load_robot_spec  # the joint spec always comes from the URDF

            spec = load_robot_spec(config.urdf) if config.urdf is not None else load_robot_spec()
        self.spec = spec
        self.control_period = 1.0 / config.control_rate_hz
        self.limits: SafetyLimits = limits_from_spec(spec, self.control_period)
        self.servo = RuckigServo(spec, config.servo_rate_hz, self.control_period)
        self.calibration: Calibration | None = None
        self._offsets = np.zeros(len(spec.joints))
        if config.calibration is not None:
            self.calibration = load_calibration(config.calibration)
            self._offsets = self.calibration.offsets_for(spec, config.calibration)
            self.calibration.check_cameras(spec, config.calibration)
        if transport is None and config.transport.kind in TRANSPORTS:
            transport = TRANSPORTS[config.transport.kind](config)
        self._transport = transport
        self._lock = threading.Lock()
        self._stop_event = threading.Event()
        self._thread: threading.Thread | None = None
        self._connected = False
        self._closed = False
        self._fault: str | None = None
        self._pending: np.ndarray | None = None
        self._applied = np.zeros(len(spec.joints))
        self._t0 = 0.0
        self.last_setpoint: Setpoint | None = None
        self.stream_stats = {"ticks": 0, "sent": 0, "missed_ticks": 0, "max_late_s": 0.0}

    @classmethod
    def from_config(cls, path: str | Path, *, spec: RobotSpec | None = None, transport: Transport | None = None) -> "RealRobotDriver":
        """Load and validate a robot config TOML (errors name the file and key), then build the driver."""
        return cls(load_config(path), spec=spec, transport=transport)

    # ------------------------------------------------------------------ configuration state
    def missing(self) -> list[str]:
        """What still has to be set up before the driver may move (empty when ready)."""
        cfg, out = self.config, []
        others = ", ".join(k for k in TRANSPORT_KINDS if k != "none")
        if self._transport is None:
            if cfg.transport.kind == "none":
                out.append(
                    f"transport.kind is 'none' — set it to one of {others} and implement "
                    "robot_hal.real_driver.Transport (connect, read_joint_state, read_stereo_images, "
                    "send_setpoint, stop, close) for it, registered with register_transport(kind, factory); "
                    "see docs/hardware.md"
                )
            else:
                out.append(
                    f"transport.kind is {cfg.transport.kind!r} but no transport is registered for it — implement "
                    "robot_hal.real_driver.Transport and call register_transport"
                    f"({cfg.transport.kind!r}, factory); see docs/hardware.md"
                )
            if cfg.transport.kind != "none" and not cfg.transport.address:
                out.append(f"transport.address is empty — set the {cfg.transport.kind} address of the robot")
        if cfg.calibration is None:
            out.append(
                'calibration file not set — set calibration = "path/to/calibration.toml" (camera intrinsics, '
                "extrinsics and joint offsets; format in docs/hardware.md)"
            )
        return out

    def _require_ready(self, what: str) -> None:
        if self._closed:
            raise RuntimeError("RealRobotDriver is closed")
        missing = self.missing()
        if missing:
            src = f" (config {self.config.source})" if self.config.source else ""
            raise HardwareNotConfigured(
                f"RealRobotDriver{src} refuses to {what}: the hardware is not configured. Missing:\n"
                + "\n".join(f"  - {m}" for m in missing)
            )
        if self._fault is not None and what != "reset":
            raise HardwareFault(f"{self._fault}; call reset() after the cause is cleared")

    # ------------------------------------------------------------------ RobotInterface
    def reset(self, home: np.ndarray | None = None) -> Observation:
        """Connect (first time), re-sync the servo to the measured state, ramp to `home` and settle."""
        self._require_ready("reset")
        if home is None:
            from robot_hal.urdf_spec import HOME_POSE

            home = HOME_POSE
        home = np.array(home, dtype=np.float64)
        if home.shape != (len(self.spec.joints),):
            raise ValueError(f"home must have shape ({len(self.spec.joints)},), got {home.shape}")
        self._stop_stream()
        if not self._connected:
            self._transport.connect()
            self._connected = True
        state = self._read_state()
        with self._lock:
            self._fault = None
            self.servo.reset(state[0])
            self._applied = np.clip(state[0], self.spec.lower, self.spec.upper)
            self._pending = None
        self._t0 = time.monotonic()
        self._start_stream()
        self._move_to(home)
        return self.observe()

    def observe(self) -> Observation:
        self._require_ready("observe")
        pos, vel = self._read_state()
        left, right = self._transport.read_stereo_images()
        h, w = self.spec.camera_height, self.spec.camera_width
        for eye, img in (("left", left), ("right", right)):
            if not isinstance(img, np.ndarray) or img.shape != (h, w, 3) or img.dtype != np.uint8:
                got = (getattr(img, "shape", None), getattr(img, "dtype", type(img).__name__))
                raise HardwareFault(f"transport returned a {eye} image {got}, expected ({h}, {w}, 3) uint8")
        return Observation(
            left=np.array(left),
            right=np.array(right),
            arm_position=pos[ARM_SLICE].copy(),
            arm_velocity=vel[ARM_SLICE].copy(),
            base=pos[BASE_SLICE].copy(),
            base_velocity=vel[BASE_SLICE].copy(),
            timestamp=time.monotonic() - self._t0,
        )

    def command(self, target: np.ndarray | None) -> CommandResult:
        """Safety-check `target` and hand it to the stream thread; returns without waiting for motion."""
        self._require_ready("command")
        if self._thread is None:
            raise RuntimeError("RealRobotDriver.command before reset()")
        with self._lock:
            res = apply_safety(target, self._applied, self.limits)
            if target is not None:
                self._pending = res.applied.copy()  # refused -> the previous target again: hold
                self._applied = res.applied.copy()
        return res

    def emergency_stop(self, reason: str = "emergency_stop() called") -> None:
        """Software e-stop: Transport.stop(), end the stream; later calls raise HardwareFault until reset()."""
        self._set_fault(reason)
        self._stop_event.set()

    def close(self) -> None:
        """Brake to rest (at most ~2 s), end the stream, stop and close the transport. Idempotent."""
        if self._closed:
            return
        self._closed = True
        if self._thread is not None and self._fault is None:
            with self._lock:
                self.servo.stop()
            deadline = time.monotonic() + 2.0
            while time.monotonic() < deadline and self._thread.is_alive():
                with self._lock:
                    if self.servo.stopped:
                        break
                time.sleep(self.servo.servo_period)
        self._stop_stream()
        if self._transport is not None:
            if self._connected:
                try:
                    self._transport.stop()
                finally:
                    self._transport.close()
            else:
                self._transport.close()

    @property
    def fault(self) -> str | None:
        """Why the stream stopped, or None."""
        return self._fault

    # ------------------------------------------------------------------ internals
    def _read_state(self) -> tuple[np.ndarray, np.ndarray]:
        js = self._transport.read_joint_state()
        d = len(self.spec.joints)
        pos = np.array(js.position, dtype=np.float64)
        vel = np.array(js.velocity, dtype=np.float64)
        if pos.shape != (d,) or vel.shape != (d,):
            raise HardwareFault(f"transport joint state has shapes {pos.shape}, {vel.shape}; expected ({d},)")
        if js.estop:
            self._set_fault("hardware emergency stop engaged")
            self._stop_event.set()
            raise HardwareFault("hardware emergency stop engaged; release it, then call reset()")
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))):
            raise HardwareFault(f"transport joint state is non-finite: position {pos}, velocity {vel}")
        return pos + self._offsets, vel

    def _move_to(self, home: np.ndarray) -> None:
        slow = dataclasses.replace(self.limits, max_step=self.limits.max_step * RESET_STEP_FRACTION)
        deadline = time.monotonic() + self.config.reset_timeout_s
        goal = np.clip(home, self.spec.lower, self.spec.upper)
        tol = self.config.reset_tolerance
        while True:
            with self._lock:
                res = apply_safety(goal, self._applied, slow)
                self._pending = res.applied.copy()
                self._applied = res.applied.copy()
            pos, _ = self._read_state()
            if self._fault is not None:
                raise HardwareFault(f"{self._fault} (during reset)")
            if np.array_equal(res.applied, goal) and np.all(np.abs(pos - goal) <= tol):
                return
            if time.monotonic() > deadline:
                err = np.abs(pos - goal)
                worst = int(np.argmax(err))
                raise HardwareFault(
                    f"reset did not reach home within reset_timeout_s={self.config.reset_timeout_s} s: "
                    f"worst DoF {worst} ({self.spec.names[worst]}) is {err[worst]:.4g} away (tolerance {tol})"
                )
            time.sleep(self.control_period)

    def _start_stream(self) -> None:
        self._stop_event.clear()
        self._thread = threading.Thread(target=self._stream, name="robot_hal-servo-stream", daemon=True)
        self._thread.start()

    def _stop_stream(self) -> None:
        self._stop_event.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self._thread = None

    def _set_fault(self, reason: str) -> None:
        with self._lock:
            first = self._fault is None
            if first:
                self._fault = reason
        if first and self._transport is not None and self._connected:
            self._transport.stop()

    def _stream(self) -> None:
        """Servo thread: one setpoint per tick on the monotonic clock; late wake-ups step the servo by
        every due tick and send only the newest setpoint; a stall past stream_timeout_s is a fault."""
        dt = self.servo.servo_period
        timeout = self.config.stream_timeout_s
        stats = self.stream_stats
        next_t = time.monotonic() + dt
        while not self._stop_event.is_set():
            wait = next_t - time.monotonic()
            if wait > 0 and self._stop_event.wait(wait):
                break
            late = time.monotonic() - next_t
            if late > timeout:
                self._set_fault(f"servo stream stalled: a tick was {late * 1e3:.1f} ms late (stream_timeout_s={timeout})")
                break
            due = 1 + int(late / dt)
            with self._lock:
                if self._pending is not None:
                    self.servo.set_target(self._pending)
                    self._pending = None
                for _ in range(due):
                    sp = self.servo.step()
            next_t += due * dt
            stats["ticks"] += due
            stats["missed_ticks"] += due - 1
            stats["max_late_s"] = max(stats["max_late_s"], late)
            try:
                self._transport.send_setpoint(sp.position - self._offsets, sp.velocity, sp.acceleration)
            except Exception as e:  # any transport failure ends the stream safely
                self._set_fault(f"transport.send_setpoint failed: {type(e).__name__}: {e}")
                break
            stats["sent"] += 1
            self.last_setpoint = sp
