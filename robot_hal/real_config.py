"""The robot config TOML of `RealRobotDriver`: typed, validated at load, unknown keys rejected.

    cfg = load_config("configs/real_robot.twin.toml")    # -> RealRobotConfig (frozen)
    cfg.transport.kind, cfg.transport.address, cfg.calibration, cfg.control_rate_hz

Every error is a `ConfigError` naming the file and the key (and the allowed keys, type or values).
Relative paths are resolved against the config file's folder. The keys are documented in
docs/hardware.md, section 2.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from dataio import typed_toml
from robot_hal.interface import CONTROL_RATE_HZ

TRANSPORT_KINDS = ("none", "zmq", "ros2", "tcp")
IMAGE_ENCODINGS = ("raw", "jpeg")
_POSITIVE = {"gt": 0}


class ConfigError(ValueError):
    """A robot config or calibration file is missing, malformed, or has an unknown/mistyped key."""


@dataclass(frozen=True)
class TransportConfig:
    kind: str = field(default="none", metadata={"choices": TRANSPORT_KINDS})  # "none" = not configured
    address: str = ""  # "tcp://host:port" for zmq, "host:port" for tcp, the node namespace for ros2
    timeout_s: float = field(default=1.0, metadata=_POSITIVE)  # connect/read timeout a transport should honour
    images: str = field(default="raw", metadata={"choices": IMAGE_ENCODINGS})  # zmq: how the robot sends the pair
    jpeg_quality: int = field(default=90, metadata={"ge": 1, "le": 100})  # zmq: JPEG quality when images = "jpeg"
    server_key: Path | None = None  # zmq CURVE: the robot server's public key file (required off loopback)
    client_key: Path | None = None  # zmq CURVE: this client's secret key file (zmq.auth certificate format)


@dataclass(frozen=True)
class CameraConfig:
    left: int | str = 0  # device id or path of the left camera
    right: int | str = 1


@dataclass(frozen=True)
class RealRobotConfig:
    """A robot config TOML (configs/real_robot.example.toml). Paths are resolved against the file's folder."""

    urdf: Path | None = None  # None: robot_hal.urdf_spec.DEFAULT_URDF
    calibration: Path | None = None  # None: not configured (the driver refuses to move)
    control_rate_hz: float = field(default=CONTROL_RATE_HZ, metadata=_POSITIVE)
    servo_rate_hz: float = field(default=240.0, metadata=_POSITIVE)
    stream_timeout_s: float = field(default=0.05, metadata=_POSITIVE)  # a servo tick later -> fault + Transport.stop()
    reset_timeout_s: float = field(default=30.0, metadata=_POSITIVE)  # reset() must reach home within this
    reset_tolerance: float = field(default=0.01, metadata=_POSITIVE)  # |measured - home| per DoF that is "at home"
    transport: TransportConfig = TransportConfig()
    cameras: CameraConfig = CameraConfig()
    source: Path | None = field(default=None, metadata={"internal": True})  # the file this was loaded from


def load_config(path: str | Path) -> RealRobotConfig:
    """Read and validate a robot config TOML (dataio.typed_toml); every error names the file and the key."""
    path = Path(path)
    cfg = typed_toml.from_table(RealRobotConfig, typed_toml.read_toml(path, ConfigError, "robot config"),
                                f"{path}:", ConfigError)
    ticks = cfg.servo_rate_hz / cfg.control_rate_hz
    if abs(ticks - round(ticks)) > 1e-6 * ticks or round(ticks) < 1:
        raise ConfigError(
            f"{path}: servo_rate_hz / control_rate_hz must be a whole number, got "
            f"{cfg.servo_rate_hz} / {cfg.control_rate_hz} = {ticks:.6g}"
        )
    tr = cfg.transport
    tr = replace(tr, **{key: _existing_path(getattr(tr, key), path, f"transport.{key}") for key in ("server_key", "client_key")})
    return replace(cfg, transport=tr, source=path,
                   **{key: _existing_path(getattr(cfg, key), path, key) for key in ("urdf", "calibration")})


def _existing_path(value: str | Path | None, file: Path, key: str) -> Path | None:
    """A path key: None/"" -> None; relative -> against the config file's folder; must exist."""
    if value is None or str(value) in ("", "."):
        return None
    p = Path(value).expanduser()
    p = p if p.is_absolute() else (file.parent / p)
    if not p.is_file():
        raise ConfigError(f"{file}: key {key!r} points to {p}, which does not exist")
    return p.resolve()
