"""The odometry frame: the base pose relative to where the episode started, as a mobile base reports it.

    m_start = to_start_frame(motor, origin)      # (..., 13) world-frame base pose → relative to origin (x0, y0, yaw0)
    motor   = from_start_frame(m_start, origin)  # the inverse

`origin` is the base pose (BASE_POSE: x, y, yaw) at the episode's first observation. Only the base
pose changes; the arm, fingers and lift pass through. Used by training (msarnn.data), every deployed
policy and the Gymnasium environments (studies.envs).
"""
from __future__ import annotations

import numpy as np

from robot_hal.interface import BASE_X, BASE_Y, BASE_YAW

BASE_FRAMES = ("world", "start")


def to_start_frame(motor: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """(..., 13) motor vectors with the base pose in the world frame → the base pose (x, y, yaw)
    relative to `origin` = (x0, y0, yaw0), expressed in the origin's frame (what odometry started
    at the episode's first step reports). Other DoF unchanged."""
    m = np.array(motor, dtype=np.float64, copy=True)
    x0, y0, th0 = (float(v) for v in origin)
    c, s = np.cos(th0), np.sin(th0)
    dx, dy = m[..., BASE_X] - x0, m[..., BASE_Y] - y0
    m[..., BASE_X], m[..., BASE_Y], m[..., BASE_YAW] = c * dx + s * dy, -s * dx + c * dy, m[..., BASE_YAW] - th0
    return m


def from_start_frame(motor: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """The inverse of `to_start_frame`."""
    m = np.array(motor, dtype=np.float64, copy=True)
    x0, y0, th0 = (float(v) for v in origin)
    c, s = np.cos(th0), np.sin(th0)
    xr, yr = m[..., BASE_X].copy(), m[..., BASE_Y].copy()
    m[..., BASE_X], m[..., BASE_Y], m[..., BASE_YAW] = x0 + c * xr - s * yr, y0 + s * xr + c * yr, m[..., BASE_YAW] + th0
    return m
