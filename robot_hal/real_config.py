"""The robot config TOML of `RealRobotDriver`: typed, validated at load, unknown keys rejected.

    cfg = load_config("configs/real_robot.twin.toml")    # -> RealRobotConfig (frozen)
    cfg.transport.kind, cfg.transport.address, cfg.calibration, cfg.control_rate_hz

Every error is a `ConfigError` naming the file and the key (and the allowed keys, type or values).
Relative paths are resolved against the config file's folder. The keys are documented in
docs/hardware.md, section 2.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from robot_hal.interface import CONTROL_RATE_HZ

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

TRANSPORT_KINDS = ("none", "zmq", "ros2", "tcp")
IMAGE_ENCODINGS = ("raw", "jpeg")


class ConfigError(ValueError):
    """A robot config or calibration file is missing, malformed, or has an unknown/mistyped key."""


@dataclass(frozen=True)
class TransportConfig:
    kind: str = "none"  # one of TRANSPORT_KINDS; "none" = not configured
    address: str = ""  # "tcp://host:port" for zmq, "host:port" for tcp, the node namespace for ros2
    timeout_s: float = 1.0  # connect/read timeout a transport implementation should honour
    images: str = "raw"  # zmq: how the robot sends the stereo pair, one of IMAGE_ENCODINGS
    jpeg_quality: int = 90  # zmq: JPEG quality 1..100 when images = "jpeg"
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
    control_rate_hz: float = CONTROL_RATE_HZ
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
    "control_rate_hz": (_NUM, CONTROL_RATE_HZ),
    "servo_rate_hz": (_NUM, 240.0),
    "stream_timeout_s": (_NUM, 0.05),
    "reset_timeout_s": (_NUM, 30.0),
    "reset_tolerance": (_NUM, 0.01),
    "transport": (dict, {}),
    "cameras": (dict, {}),
}
_TRANSPORT_KEYS = {"kind": (str, "none"), "address": (str, ""), "timeout_s": (_NUM, 1.0), "images": (str, "raw"),
                   "jpeg_quality": (int, 90), "server_key": (str, None), "client_key": (str, None)}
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
    if tr["images"] not in IMAGE_ENCODINGS:
        raise ConfigError(f"{path}: key 'transport.images' is {tr['images']!r}; allowed values: {', '.join(IMAGE_ENCODINGS)}")
    if not 1 <= tr["jpeg_quality"] <= 100:
        raise ConfigError(f"{path}: key 'transport.jpeg_quality' must be in 1..100, got {tr['jpeg_quality']}")
    if not tr["timeout_s"] > 0:
        raise ConfigError(f"{path}: key 'transport.timeout_s' must be > 0, got {tr['timeout_s']}")
    for key in ("server_key", "client_key"):
        tr[key] = _existing_path(tr[key], path, f"transport.{key}")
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
        raw[key] = _existing_path(raw[key], path, key)
    return RealRobotConfig(**raw, transport=TransportConfig(**tr), cameras=CameraConfig(**cams), source=path)


def _existing_path(value: str | None, file: Path, key: str) -> Path | None:
    """A path key: None/"" -> None; relative -> against the config file's folder; must exist."""
    if not value:
        return None
    p = Path(value).expanduser()
    p = p if p.is_absolute() else (file.parent / p)
    if not p.is_file():
        raise ConfigError(f"{file}: key {key!r} points to {p}, which does not exist")
    return p.resolve()
