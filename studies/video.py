"""Frames a person can look at: stereo side by side, stage flags, attention points; MP4 and PNG strips.

    frame = compose_frame(left, right, flags={"coarse": True, "precise": False}, step=12,
                          points={"left": P (N,2), "right": P (N,2)},         # extracted P_t (red dots)
                          predicted={"left": P̂ (N,2), "right": P̂ (N,2)})     # predicted P̂_{t+1} (blue rings)
    write_mp4([frame, ...], "episode.mp4", fps=10)
    write_strip([frame, ...], "strip.png", every=15)

Attention points are in normalized (row, col) ∈ [0, 1] image coordinates, as the policy reports them.
Colours follow the paper's figures: red dots P_t, blue circles P̂_{t+1}, green channel numbers; every
frame carries a legend strip that says so (`LEGEND_H` pixels under the eyes).
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import cv2
import numpy as np

from dataio.atomic import apply_umask

SCALE = 2  # upscale 256×128 eyes for legibility


def _draw_points(img: np.ndarray, pts, color, filled: bool, label: bool) -> None:
    if pts is None:
        return
    h, w = img.shape[:2]
    for k, (r, c) in enumerate(np.asarray(pts, dtype=np.float64).reshape(-1, 2)):
        if not np.isfinite(r + c):
            continue
        x, y = int(round(c * (w - 1))), int(round(r * (h - 1)))
        if filled:
            cv2.circle(img, (x, y), 3, color, -1, lineType=cv2.LINE_AA)
        else:
            cv2.circle(img, (x, y), 7, color, 1, lineType=cv2.LINE_AA)
        if label:
            cv2.putText(img, str(k), (x + 5, y - 5), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 200, 0), 1, cv2.LINE_AA)


def compose_frame(left: np.ndarray, right: np.ndarray, flags: dict[str, bool] | None = None, step: int | None = None,
                  points: dict | None = None, predicted: dict | None = None, title: str = "") -> np.ndarray:
    """(H, W, 3) uint8 RGB eyes → one RGB frame (SCALE·H + 22 + LEGEND_H, 2·SCALE·W + 4, 3) with annotations:
    a banner (step, title, stage flags) above the eyes and the legend of the marks below them."""
    eyes = []
    for side, img in (("left", left), ("right", right)):
        big = cv2.resize(np.ascontiguousarray(img), None, fx=SCALE, fy=SCALE, interpolation=cv2.INTER_NEAREST)
        _draw_points(big, (predicted or {}).get(side), (40, 90, 255), filled=False, label=False)
        _draw_points(big, (points or {}).get(side), (255, 30, 30), filled=True, label=True)
        eyes.append(big)
    h = eyes[0].shape[0]
    gap = np.full((h, 4, 3), 255, np.uint8)
    body = np.concatenate([eyes[0], gap, eyes[1]], axis=1)
    banner = np.full((22, body.shape[1], 3), 30, np.uint8)
    x = 4
    text = (f"t={step:03d} " if step is not None else "") + title
    cv2.putText(banner, text, (x, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (230, 230, 230), 1, cv2.LINE_AA)
    x += 8 * len(text) + 10
    for name, ok in (flags or {}).items():
        color = (60, 220, 60) if ok else (150, 150, 150)
        label = f"{name}:{'yes' if ok else 'no'}"
        cv2.putText(banner, label, (x, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, color, 1, cv2.LINE_AA)
        x += 8 * len(label) + 12
    return np.concatenate([banner, body, _legend(body.shape[1])], axis=0)


LEGEND_H = 18  # the legend strip under the eyes (every frame has it, so an mp4's frames keep one size)


def _legend(width: int) -> np.ndarray:
    """The marks explained, drawn with the marks themselves: P_t, predicted P_t+1, channel number, stage flags."""
    strip = np.full((LEGEND_H, width, 3), 30, np.uint8)
    y, font, grey = LEGEND_H // 2, cv2.FONT_HERSHEY_SIMPLEX, (200, 200, 200)

    def text(x: int, label: str, color=grey) -> int:
        cv2.putText(strip, label, (x, y + 4), font, 0.38, color, 1, cv2.LINE_AA)
        return x + int(cv2.getTextSize(label, font, 0.38, 1)[0][0]) + 14

    cv2.circle(strip, (8, y), 3, (255, 30, 30), -1, lineType=cv2.LINE_AA)
    x = text(16, "attention point P_t")
    cv2.circle(strip, (x + 6, y), 7, (40, 90, 255), 1, lineType=cv2.LINE_AA)
    x = text(x + 16, "predicted P_t+1")
    x = text(x, "0-9", (0, 200, 0))
    x = text(x - 10, "channel")
    x = text(x, "stage:yes", (60, 220, 60))
    text(x - 10, "/ no", (150, 150, 150))
    return strip


def _atomic_target(path: Path) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.stem + ".", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    apply_umask(tmp)  # mkstemp makes 0600; the video is as readable as any file the user writes
    return tmp


def write_mp4(frames: list[np.ndarray], path: str | Path, fps: float) -> Path:
    """Write RGB frames as an MP4 (mp4v), atomically; `fps` is the control rate the frames were taken at."""
    path = Path(path)
    if not frames:
        raise ValueError(f"{path}: no frames to write")
    h, w = frames[0].shape[:2]
    tmp = _atomic_target(path)
    writer = cv2.VideoWriter(tmp, cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    if not writer.isOpened():
        os.unlink(tmp)
        raise RuntimeError(f"{path}: OpenCV could not open an mp4v writer")
    for f in frames:
        writer.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    writer.release()
    os.replace(tmp, path)
    return path


def write_strip(frames: list[np.ndarray], path: str | Path, every: int = 15, columns: int = 2) -> Path:
    """A PNG contact sheet of every `every`-th frame, `columns` wide, atomically."""
    path = Path(path)
    picked = frames[::every] or frames[:1]
    if not picked:
        raise ValueError(f"{path}: no frames")
    h, w = picked[0].shape[:2]
    rows = -(-len(picked) // columns)
    sheet = np.full((rows * h, columns * w, 3), 255, np.uint8)
    for i, f in enumerate(picked):
        r, c = divmod(i, columns)
        sheet[r * h:(r + 1) * h, c * w:(c + 1) * w] = f
    tmp = _atomic_target(path)
    if not cv2.imwrite(tmp, cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR)):
        os.unlink(tmp)
        raise RuntimeError(f"{path}: could not write PNG")
    os.replace(tmp, path)
    return path


def episode_frames(episode, every: int = 1) -> list[np.ndarray]:
    """Frames of a stored dataset episode (dataio.dataset.Episode) with its stage flags."""
    names = episode.meta["stage_names"]
    out = []
    for t in range(0, episode.length, every):
        flags = {n: bool(v) for n, v in zip(names, episode.stages[t])}
        out.append(compose_frame(episode.left[t], episode.right[t], flags, step=t, title=episode.meta["task"]))
    return out
