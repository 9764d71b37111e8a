"""The base pose's frames, torch-free (the ONNX deployment path imports this without torch).

    m_start = to_start_frame(motor, origin)      # (..., 13) world-frame base pose → relative to origin (x0, y0, yaw0)
    motor   = from_start_frame(m_start, origin)  # the inverse
"""
from __future__ import annotations

import numpy as np

BASE_FRAMES = ("world", "start")
BASE = slice(9, 12)  # base x, y, yaw in the 13-D motor vector (robot_hal.interface)


def to_start_frame(motor: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """(..., 13) motor vectors with the base pose in the world frame → the base pose (x, y, yaw)
    relative to `origin` = (x0, y0, yaw0), expressed in the origin's frame (what odometry started
    at the episode's first step reports). Other DoF unchanged."""
    m = np.array(motor, dtype=np.float64, copy=True)
    x0, y0, th0 = (float(v) for v in origin)
    c, s = np.cos(th0), np.sin(th0)
    dx, dy = m[..., 9] - x0, m[..., 10] - y0
    m[..., 9], m[..., 10], m[..., 11] = c * dx + s * dy, -s * dx + c * dy, m[..., 11] - th0
    return m


def from_start_frame(motor: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """The inverse of `to_start_frame`."""
    m = np.array(motor, dtype=np.float64, copy=True)
    x0, y0, th0 = (float(v) for v in origin)
    c, s = np.cos(th0), np.sin(th0)
    xr, yr = m[..., 9].copy(), m[..., 10].copy()
    m[..., 9], m[..., 10], m[..., 11] = x0 + c * xr - s * yr, y0 + s * xr + c * yr, m[..., 11] + th0
    return m
