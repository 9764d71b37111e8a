"""Torch-free preprocessing shared by training (msarnn.data) and every deployed policy (msarnn.policy,
msarnn.onnx_export): the image resize, and the base pose's odometry frame (robot_hal.odometry, re-exported).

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


from robot_hal.interface import BASE_POSE as BASE  # noqa: E402  base x, y, yaw in the motor vector
from robot_hal.odometry import BASE_FRAMES, from_start_frame, to_start_frame  # noqa: E402,F401  (re-exported)
