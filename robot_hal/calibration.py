"""The calibration file (TOML, format 1): both cameras' intrinsics/extrinsics and joint offsets.

    cal = load_calibration("configs/twin_calibration.toml")   # -> Calibration
    offsets = cal.offsets_for(spec, path)   # (D,) calibrated = raw + offset [rad | m]

The format is docs/hardware.md, section 3; every check failure is a `ConfigError` naming the file
and the key.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robot_hal.interface import RobotSpec
from robot_hal.real_config import _NUM, ConfigError, _read_toml, _take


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
