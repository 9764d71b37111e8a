"""The link between `RealRobotDriver` and one robot: the `Transport` class and its registry.

    register_transport("zmq", factory)     # factory(config: RealRobotConfig) -> Transport
    TRANSPORTS["zmq"](config)              # what RealRobotDriver does for transport.kind = "zmq"

Two ways a transport can split the work with the robot (docs/hardware.md says which to pick):
  * servo on the policy computer (`servo_on_robot = False`, the default): the driver runs the
    jerk-limited servo and calls `send_setpoint` at servo rate;
  * servo on the robot computer (`servo_on_robot = True`): the driver sends each safety-checked
    control-rate target with `send_target`, and the robot's own safety + servo + watchdog follow it
    (robot_hal.zmq_server is that robot side). `reset_robot(home)` then brings the robot to home.
"""
from __future__ import annotations

import abc
import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np

from robot_hal.real_config import TRANSPORT_KINDS

if TYPE_CHECKING:
    from robot_hal.real_config import RealRobotConfig


class HardwareNotConfigured(RuntimeError):
    """The driver has no transport and/or calibration yet; the message lists every missing item."""


class HardwareFault(RuntimeError):
    """The stream stopped for safety (e-stop, stalled stream, transport error); call reset() to resume."""


class TransportError(RuntimeError):
    """The link failed (timeout, no connection, rejected request); the message is one line naming why.
    The driver turns it into a fault: Transport.stop(), HardwareFault."""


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

    `observe` calls `read_joint_state` and then `read_stereo_images`: a transport that receives both
    in one message returns the images of the state it just read.
    """

    #: True: the robot runs safety + servo itself; the driver calls send_target / reset_robot and
    #: streams no setpoints (module docstring).
    servo_on_robot: bool = False
    #: True: the base takes velocity commands (a twist) rather than poses: with the servo here the
    #: driver calls `send_base_twist` after every `send_setpoint` with the servo's base velocity in
    #: the robot's own frame (robot_hal.odometry.base_twist); docs/hardware.md, "A base commanded by velocity".
    base_velocity_command: bool = False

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

    def send_base_twist(self, twist: np.ndarray) -> None:
        """base_velocity_command only: (3,) vx [m/s] forward, vy [m/s] left, wz [rad/s], robot frame, at servo
        rate (the base part of the setpoint just sent, differentiated and rotated; the lift stays a position)."""
        raise NotImplementedError(f"{type(self).__name__} commands the base by pose (base_velocity_command = False)")

    def send_target(self, target: np.ndarray) -> None:
        """servo_on_robot only: one safety-checked control-rate target (D,), raw units; never blocks on motion."""
        raise NotImplementedError(f"{type(self).__name__} streams setpoints (servo_on_robot = False)")

    def reset_robot(self, home: np.ndarray | None) -> None:
        """servo_on_robot only: bring the robot to `home` (D,) raw units (None: the robot's own start
        pose), blocking until it is there; raise on failure."""
        raise NotImplementedError(f"{type(self).__name__} streams setpoints (servo_on_robot = False)")


TransportFactory = Callable[["RealRobotConfig"], Transport]
TRANSPORTS: dict[str, TransportFactory] = {}
#: transports that ship here, imported on first use (so robot_hal needs pyzmq only when it is used)
BUILTIN_TRANSPORTS = {"zmq": "robot_hal.zmq_transport:ZmqTransport"}


def transport_factory(kind: str) -> TransportFactory | None:
    """The factory registered for `kind`, else the built-in one (imported now), else None."""
    if kind in TRANSPORTS:
        return TRANSPORTS[kind]
    if kind in BUILTIN_TRANSPORTS:
        module, name = BUILTIN_TRANSPORTS[kind].split(":")
        return getattr(importlib.import_module(module), name)
    return None


def register_transport(kind: str, factory: TransportFactory) -> None:
    """Make `transport.kind = kind` in robot configs build its transport with `factory(config)`."""
    if kind not in TRANSPORT_KINDS or kind == "none":
        raise ValueError(f"transport kind must be one of {', '.join(k for k in TRANSPORT_KINDS if k != 'none')}, got {kind!r}")
    TRANSPORTS[kind] = factory
