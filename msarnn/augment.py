"""Training augmentation of stereo frame sequences, drawn once per sequence and applied identically at every
time step and to both eyes (the reasons: msarnn.data's module docstring): `augment` (shift, photometry,
zoom-out, backdrop, per DataConfig), `zoom_out`, `paint_backdrop`. Frames are (T, 2, 3, H, W) float in
[0, 1]; keypoints (T, 2, K, 2) (row, col) in [0, 1] follow every geometric change."""
from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from msarnn.config import DataConfig


def augment(frames: torch.Tensor, rng: np.random.Generator, aug: DataConfig,
             keypoints: np.ndarray | None = None) -> tuple[torch.Tensor, np.ndarray | None]:
    """frames (T, 2, 3, H, W) float [0, 1]; one draw for the whole sequence, both eyes. Keypoints
    (T, 2, K, 2) (row, col) in [0, 1] move with the image shift and the zoom."""
    t, e, c, h, w = frames.shape
    if aug.shift_px > 0:
        s = aug.shift_px
        dy, dx = (int(v) for v in rng.integers(-s, s + 1, size=2))
        padded = F.pad(frames.reshape(t * e, c, h, w), (s, s, s, s), mode="replicate")
        frames = padded[:, :, s - dy: s - dy + h, s - dx: s - dx + w].reshape(t, e, c, h, w)
        if keypoints is not None:
            keypoints = keypoints + np.array([dy / max(h - 1, 1), dx / max(w - 1, 1)], dtype=np.float32)
    if aug.brightness > 0 or aug.contrast > 0 or aug.color > 0:
        b = rng.uniform(1 - aug.brightness, 1 + aug.brightness)
        k = rng.uniform(1 - aug.contrast, 1 + aug.contrast)
        g = rng.uniform(1 - aug.color, 1 + aug.color, size=3)
        gain = torch.as_tensor(b * g, dtype=frames.dtype).reshape(1, 1, 3, 1, 1)
        frames = (((frames - 0.5) * k + 0.5) * gain).clamp_(0.0, 1.0)
    if aug.zoom_out > 0:  # drawn last: the draws above are those of configs without it
        scale = float(rng.uniform(1.0 - aug.zoom_out, 1.0))
        if aug.zoom_prob >= 1.0 or rng.uniform() < aug.zoom_prob:   # no extra draw at the default 1
            frames, keypoints = zoom_out(frames, scale, keypoints, aug.zoom_focus)
    if aug.backdrop > 0 and rng.uniform() < aug.backdrop:  # drawn after the zoom, for the same reason
        frames = paint_backdrop(frames, rng, keypoints)
    return frames, keypoints


BACKDROP_SIDES = (0.2, 0.6)  # the rectangle's sides as fractions of the image's
BACKDROP_MARGIN = 0.06       # and its distance from every task keypoint (fraction of the image side)
BACKDROP_TRIES = 20


def paint_backdrop(frames: torch.Tensor, rng: np.random.Generator, keypoints: np.ndarray | None = None) -> torch.Tensor:
    """frames (T, 2, 3, H, W) float [0, 1] with one rectangle of a uniform random colour painted at the same
    image place in every frame and both eyes (a far board has almost no disparity), its sides drawn in
    BACKDROP_SIDES of the image's. With keypoints (T, 2, K, 2) (row, col) in [0, 1] it is placed where it
    covers none of them (± BACKDROP_MARGIN) in any frame; when no such place is found in BACKDROP_TRIES
    draws the frames are returned unchanged. A sequence-constant patch because L_p predicts the next
    frame's points: a patch that jumped between steps would be an unpredictable change of the target."""
    t, e, c, h, w = frames.shape
    kp = None
    if keypoints is not None:
        kp = keypoints.reshape(-1, 2)
        kp = kp[np.isfinite(kp).all(axis=1)]
    for _ in range(BACKDROP_TRIES):
        fh, fw = rng.uniform(*BACKDROP_SIDES, size=2)
        top, left = rng.uniform(0.0, 1.0 - fh), rng.uniform(0.0, 1.0 - fw)
        colour = rng.uniform(0.0, 1.0, size=3)
        m = BACKDROP_MARGIN
        if kp is not None and len(kp) and np.any((kp[:, 0] > top - m) & (kp[:, 0] < top + fh + m)
                                                  & (kp[:, 1] > left - m) & (kp[:, 1] < left + fw + m)):
            continue
        r0, r1 = int(round(top * h)), max(int(round(top * h)) + 1, int(round((top + fh) * h)))
        c0, c1 = int(round(left * w)), max(int(round(left * w)) + 1, int(round((left + fw) * w)))
        out = frames.clone()
        out[..., r0:r1, c0:c1] = torch.as_tensor(colour, dtype=frames.dtype).reshape(3, 1, 1)
        return out
    return frames


def zoom_out(frames: torch.Tensor, scale: float, keypoints: np.ndarray | None = None,
             focus: tuple[float, ...] = ()) -> tuple[torch.Tensor, np.ndarray | None]:
    """frames (T, 2, 3, H, W) shrunk by `scale` ≤ 1 (area filter), the border filled by edge replication: the
    scene as from further away. Keypoints (T, 2, K, 2) follow.

    focus = () shrinks about the image centre at whole-pixel placement (the recipes before 2026-12-25): a
    pinhole camera backing off along its own axis. focus = (row, col), normalized like the keypoints and
    possibly outside [0, 1], shrinks about that point at sub-pixel placement (bilinear, edge-replicated):
    a camera backing off along any straight line, whose focus of expansion is where that line's direction
    projects. A robot that drives backwards with a camera pitched down moves the scene towards the horizon,
    not towards the image centre (`PybulletRobot.drive_focus`; docs/model.md, "Thirteenth session"). Every
    point at one depth moves the same way, u' − f = s·(u − f) with s = Z / (Z + Δ·cos θ), Z its depth along
    the optical axis, Δ the distance backed off, θ the angle between the drive and that axis."""
    t, e, c, h, w = frames.shape
    nh, nw = max(2, round(h * scale)), max(2, round(w * scale))
    if (nh, nw) == (h, w):
        return frames, keypoints
    small = F.interpolate(frames.reshape(t * e, c, h, w), size=(nh, nw), mode="area")
    if not focus:
        top, left = (h - nh) // 2, (w - nw) // 2
        out = F.pad(small, (left, w - nw - left, top, h - nh - top), mode="replicate").reshape(t, e, c, h, w)
    else:
        fr, fc = (float(v) for v in focus)
        # pixel-centre scales (align_corners): small's pixel j sits at top + j on the output's pixel grid
        top = fr * (h - 1) * (1.0 - (nh - 1) / (h - 1))
        left = fc * (w - 1) * (1.0 - (nw - 1) / (w - 1))
        gy = 2.0 * (torch.arange(h, dtype=frames.dtype) - top) / (nh - 1) - 1.0
        gx = 2.0 * (torch.arange(w, dtype=frames.dtype) - left) / (nw - 1) - 1.0
        grid = torch.stack(torch.meshgrid(gx, gy, indexing="xy"), dim=-1)           # (H, W, 2) as (x, y)
        out = F.grid_sample(small, grid.expand(t * e, h, w, 2), mode="bilinear", padding_mode="border",
                            align_corners=True).reshape(t, e, c, h, w)
    if keypoints is not None:
        rows = (top + keypoints[..., 0] * (nh - 1)) / max(h - 1, 1)
        cols = (left + keypoints[..., 1] * (nw - 1)) / max(w - 1, 1)
        keypoints = np.stack([rows, cols], axis=-1).astype(np.float32)
    return out, keypoints
