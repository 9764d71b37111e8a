"""Torch-free preprocessing shared by training (msarnn.data) and every deployed policy (msarnn.policy,
msarnn.onnx_export): the image resize and the base pose's odometry frame.

    small   = resize_images(images, H, W)        # (..., H0, W0, 3) uint8 → (..., H, W, 3), cv2 INTER_AREA
    m_start = to_start_frame(motor, origin)      # (..., 13) world-frame base pose → relative to origin (x0, y0, yaw0)
    motor   = from_start_frame(m_start, origin)  # the inverse
"""
from __future__ import annotations

import cv2
import numpy as np


def resize_images(images: np.ndarray, height: int, width: int) -> np.ndarray:
    """(..., H0, W0, 3) uint8 → (..., height, width, 3) uint8 with cv2 INTER_AREA (copy if same size)."""
    images = np.asarray(images)
    if images.dtype != np.uint8 or images.ndim < 3 or images.shape[-1] != 3:
        raise ValueError(f"images must be (..., H, W, 3) uint8, got {images.shape} {images.dtype}")
    if images.shape[-3:-1] == (height, width):
        return images.copy()
    flat = images.reshape(-1, *images.shape[-3:])
    out = np.empty((flat.shape[0], height, width, 3), dtype=np.uint8)
    for i, img in enumerate(flat):
        out[i] = cv2.resize(img, (width, height), interpolation=cv2.INTER_AREA)
    return out.reshape(*images.shape[:-3], height, width, 3)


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
