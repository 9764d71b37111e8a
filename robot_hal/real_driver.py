"""The hardware backend: `RealRobotDriver`, the same `RobotInterface` as the twin, over a `Transport`.

    driver = RealRobotDriver.from_config("configs/real_robot.twin.toml")   # typed, validated config
    obs = driver.reset()            # raises HardwareNotConfigured (listing what is missing) until a
                                    # transport and a calibration file are configured
    res = driver.command(target)    # safety -> the robot; returns at once (time runs by itself)
    driver.close()

The pieces live beside it: `robot_hal.real_config` (the config TOML), `robot_hal.calibration` (the
calibration file), `robot_hal.transport` (the Transport class and its registry),
`robot_hal.zmq_transport` (the ZeroMQ transport, kind "zmq", and its robot side robot_hal.zmq_server).

Two pipelines, chosen by the transport (`Transport.servo_on_robot`):
  * servo here (False): `command` runs `robot_hal.safety.apply_safety` against the last applied
    target and hands the result to a background thread that steps a `robot_hal.servo.RuckigServo`
    at servo_rate_hz on the monotonic clock and streams each setpoint to `Transport.send_setpoint`;
  * servo on the robot (True, the zmq transport): `command` runs the same safety and sends the
    target with `Transport.send_target`; the robot's own safety, servo and watchdog follow it, and
    `reset` asks the robot to go home (`Transport.reset_robot`). No stream thread.
Joint offsets from the calibration file map between hardware readings and the model's units:
calibrated = raw + offset (observe) and raw = calibrated - offset (setpoints and targets).

Safety layers (docs/hardware.md has the full story):
  * per command: non-finite targets refused (the robot holds the last target), joint-range and
    per-period step clipping, reported in the CommandResult;
  * servo watchdog: no target for two control periods -> brake to rest and hold. When the stream
    thread wakes late it advances the servo by every tick that is due, so servo time — and with it
    the watchdog — follows the wall clock (with the servo on the robot, the robot server's watchdog);
  * stream watchdog: a servo tick later than `stream_timeout_s` (a stalled process), a transport
    error or timeout (TransportError) -> fault: `Transport.stop()` (hardware hold/brake), the
    stream ends, and every later call raises HardwareFault until `reset()`;
  * e-stop: `JointState.estop` read back from the hardware, or `emergency_stop()` -> the same fault.

Transports: "zmq" ships (robot_hal.zmq_transport); "ros2" and "tcp" are integration points filled
by `register_transport(kind, factory)`; tests drive the streaming logic with an in-memory transport.
Shapes: (D,) float64 motor vectors, D = 13, motor order of robot_hal.interface; images (H, W, 3) uint8.
"""
from __future__ import annotations

import dataclasses
import threading
import time
from pathlib import Path

import numpy as np

from robot_hal.calibration import Calibration, CameraCalibration, load_calibration
from robot_hal.interface import (
    CommandResult,
    Observation,
    RobotInterface,
    RobotSpec,
)
from robot_hal.interface import BASE_POSE
from robot_hal.odometry import base_twist
from robot_hal.real_config import (
    TRANSPORT_KINDS,
    CameraConfig,
    ConfigError,
    RealRobotConfig,
    TransportConfig,
    load_config,
)
from robot_hal.safety import SafetyLimits, apply_safety, limits_from_spec
from robot_hal.servo import RuckigServo, Setpoint
from robot_hal.transport import (
    BUILTIN_TRANSPORTS,
    TRANSPORTS,
    HardwareFault,
    HardwareNotConfigured,
    JointState,
    Transport,
    TransportError,
    register_transport,
    transport_factory,
)

__all__ = [
    "Calibration", "CameraCalibration", "CameraConfig", "ConfigError", "HardwareFault", "HardwareNotConfigured",
    "JointState", "RealRobotConfig", "RealRobotDriver", "TRANSPORTS", "TRANSPORT_KINDS", "Transport",
    "TransportConfig", "TransportError", "load_calibration", "load_config", "register_transport",
]

RESET_STEP_FRACTION = 0.5  # reset() ramps toward home at half the per-period step limit


def stream_ticks_due(late: float, dt: float, timeout: float) -> tuple[int, str | None]:
    """The stream watchdog's rule for a servo-thread wake-up `late` seconds after its tick (servo period
    `dt`): (ticks to step now = 1 + the whole ticks missed, None), or (0, the fault) when it is later
    than `timeout` (stream_timeout_s). Pure, so tests check it exactly."""
    if late > timeout:
        return 0, f"servo stream stalled: a tick was {late * 1e3:.1f} ms late (stream_timeout_s={timeout})"
    return 1 + max(0, int(late / dt + 1e-9)), None  # 1e-9: a wake-up exactly k ticks late owes k + 1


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
        if transport is None and config.transport.kind != "none" and config.transport.address:
            factory = transport_factory(config.transport.kind)
            if factory is not None:
                transport = factory(config)
        self._transport = transport
        self._remote = bool(getattr(transport, "servo_on_robot", False))  # the robot runs the servo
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
        self._remote_ready = False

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
                    f"transport.kind is 'none' — set it to one of {others}: \"zmq\" ships (a robot server, "
                    "robot_hal.zmq_server, on the robot's computer); for another middleware implement "
                    "robot_hal.transport.Transport (connect, read_joint_state, read_stereo_images, "
                    "send_setpoint, stop, close) and register it with register_transport(kind, factory); "
                    "see docs/hardware.md"
                )
            elif cfg.transport.kind in BUILTIN_TRANSPORTS:
                pass  # ships here: only the address can be missing (below)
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

    def require_ready(self, what: str = "move") -> None:
        """Raise HardwareNotConfigured (what is missing, one item a line) unless the driver may `what`."""
        self._require_ready(what)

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
        """Connect (first time), re-sync the servo to the measured state, ramp to `home` and settle.
        With the servo on the robot: the robot goes to `home` itself (None: the robot's own home — the
        scenario episode's start pose on a twin server) and the driver syncs its safety state to it."""
        self._require_ready("reset")
        home_given = home
        if home is None:
            from robot_hal.urdf_spec import HOME_POSE

            home = HOME_POSE
        home = np.array(home, dtype=np.float64)
        if home.shape != (len(self.spec.joints),):
            raise ValueError(f"home must have shape ({len(self.spec.joints)},), got {home.shape}")
        self._stop_stream()
        if self._remote:
            return self._reset_remote(None if home_given is None else home)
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
        try:
            left, right = self._transport.read_stereo_images()
        except TransportError as e:
            self._set_fault(str(e))
            raise HardwareFault(str(e)) from None
        h, w = self.spec.camera_height, self.spec.camera_width
        for eye, img in (("left", left), ("right", right)):
            if not isinstance(img, np.ndarray) or img.shape != (h, w, 3) or img.dtype != np.uint8:
                got = (getattr(img, "shape", None), getattr(img, "dtype", type(img).__name__))
                raise HardwareFault(f"transport returned a {eye} image {got}, expected ({h}, {w}, 3) uint8")
        return Observation.from_motor(np.array(left), np.array(right), pos, vel, timestamp=time.monotonic() - self._t0)

    def command(self, target: np.ndarray | None) -> CommandResult:
        """Safety-check `target` and hand it to the stream thread; returns without waiting for motion."""
        self._require_ready("command")
        if self._thread is None and not self._remote_ready:
            raise RuntimeError("RealRobotDriver.command before reset()")
        with self._lock:
            res = apply_safety(target, self._applied, self.limits)
            if target is not None:
                self._pending = res.applied.copy()  # refused -> the previous target again: hold
                self._applied = res.applied.copy()
        if self._remote and target is not None:
            try:
                self._transport.send_target(res.applied - self._offsets)
            except TransportError as e:
                self._set_fault(str(e))
                raise HardwareFault(str(e)) from None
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
        self._remote_ready = False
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

    @property
    def offsets(self) -> np.ndarray:
        """(D,) the calibration's joint offsets: calibrated = raw + offsets."""
        return self._offsets.copy()

    @property
    def transport(self) -> Transport | None:
        """The link to the robot (its `stats`, and for the zmq transport the twin-only `twin` facts)."""
        return self._transport

    # ------------------------------------------------------------------ internals
    def _reset_remote(self, home: np.ndarray | None) -> Observation:
        """Servo on the robot: connect, ask the robot to go home (None: its own start pose), sync safety."""
        self._remote_ready = False
        try:
            if not self._connected:
                self._transport.connect()
                self._connected = True
            self._transport.reset_robot(None if home is None else home - self._offsets)
        except TransportError as e:
            raise HardwareFault(f"{e} (during reset)") from None
        with self._lock:
            self._fault = None
        state = self._read_state()
        with self._lock:
            self._applied = np.clip(state[0], self.spec.lower, self.spec.upper)
            self._pending = None
        self._t0 = time.monotonic()
        self._remote_ready = True
        return self.observe()

    def _read_state(self) -> tuple[np.ndarray, np.ndarray]:
        try:
            js = self._transport.read_joint_state()
        except TransportError as e:
            self._set_fault(str(e))
            self._stop_event.set()
            raise HardwareFault(str(e)) from None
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
            try:
                self._transport.stop()
            except TransportError:  # the link is what failed; the robot's own watchdog holds it
                pass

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
            due, stalled = stream_ticks_due(late, dt, timeout)
            if stalled:
                self._set_fault(stalled)
                break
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
                if self._transport.base_velocity_command:
                    self._transport.send_base_twist(base_twist(sp.position[BASE_POSE], sp.velocity[BASE_POSE]))
            except Exception as e:  # any transport failure ends the stream safely
                self._set_fault(f"transport.send_setpoint failed: {type(e).__name__}: {e}")
                break
            stats["sent"] += 1
            self.last_setpoint = sp
