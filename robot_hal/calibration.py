"""The calibration file (TOML, format 1): both cameras' intrinsics/extrinsics and joint offsets.

    cal = load_calibration("configs/twin_calibration.toml")   # -> Calibration
    offsets = cal.offsets_for(spec, path)   # (D,) calibrated = raw + offset [rad | m]

The format is docs/hardware.md, section 3; every check failure is a `ConfigError` naming the file
and the key.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dataio import typed_toml
from robot_hal.interface import RobotSpec
from robot_hal.real_config import ConfigError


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


@dataclass(frozen=True)
class _CameraTable:
    """One eye's table as the file holds it (typed by dataio.typed_toml; shapes checked below)."""

    width: int = field(metadata={"gt": 0})
    height: int = field(metadata={"gt": 0})
    K: list[list[float]]
    distortion: list[float]
    T_base_camera: list[list[float]]


@dataclass(frozen=True)
class _Cameras:
    left: _CameraTable
    right: _CameraTable


@dataclass(frozen=True)
class _CalibrationFile:
    cameras: _Cameras
    format: int = 1
    joint_offsets: dict[str, float] = field(default_factory=dict)


def load_calibration(path: str | Path) -> Calibration:
    """Read and validate a calibration TOML (format 1, docs/hardware.md)."""
    path = Path(path)
    raw = typed_toml.from_table(_CalibrationFile, typed_toml.read_toml(path, ConfigError, "calibration file"),
                                f"{path}:", ConfigError)
    if raw.format != 1:
        raise ConfigError(f"{path}: key 'format' is {raw.format}; this driver reads format 1")
    eyes = {}
    for eye in ("left", "right"):
        c, key = getattr(raw.cameras, eye), f"cameras.{eye}"
        cam = eyes[eye] = CameraCalibration(
            width=c.width,
            height=c.height,
            K=_matrix(c.K, (3, 3), path, f"{key}.K"),
            distortion=_matrix(c.distortion, None, path, f"{key}.distortion"),
            T_base_camera=_matrix(c.T_base_camera, (4, 4), path, f"{key}.T_base_camera"),
        )
        if cam.distortion.ndim != 1 or cam.distortion.shape[0] not in (4, 5, 8):
            raise ConfigError(f"{path}: {key}.distortion must have 4, 5 or 8 entries, got shape {cam.distortion.shape}")
        if not (cam.K[0, 0] > 0 and cam.K[1, 1] > 0 and np.allclose(cam.K[2], [0, 0, 1])):
            raise ConfigError(f"{path}: {key}.K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0")
        R = cam.T_base_camera[:3, :3]
        if not (np.allclose(R @ R.T, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0 and np.allclose(cam.T_base_camera[3], [0, 0, 0, 1])):
            raise ConfigError(f"{path}: {key}.T_base_camera must be a rigid transform (orthonormal rotation, last row 0 0 0 1)")
    return Calibration(left=eyes["left"], right=eyes["right"], joint_offsets=dict(raw.joint_offsets))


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
