"""Longer approaches synthesised from a demonstration (issue 21; stage 2's `[stage2] approach_copies`): a
straight drive of `extra` m prepended to its motor vectors (`extended_approach`) and commands
(`extended_targets`), and the frames of that drive — the first frame zoomed out as from further back about the
drive focus, growing back while the base drives, the robot's own body left in place (`approach_frames`,
`fill_rows`). Motor vectors are (T, 13), model view; frames (2, 3, H, W) float in [0, 1]."""
from __future__ import annotations

import math

import numpy as np
import torch

from msarnn.augment import zoom_out


def extended_approach(motor: np.ndarray, base_repr: str, extra: float) -> tuple[np.ndarray, int] | None:
    """A demonstration's (T, 13) motor vectors (model view) preceded by a drive of `extra` m straight ahead
    along the start heading, at the demonstration's own median drive speed, the arm and everything else
    held as at its first step: ((n + T, 13), n prefix steps), or None when the base never drives forward.
    Pose view (odometry frame): the prefix runs x from 0 to `extra` and the demonstration's poses move
    `extra` ahead; velocity view: the prefix's displacements are (v, 0, 0), the demonstration's own stay."""
    x = motor[:, 9] if base_repr == "pose" else np.cumsum(motor[:, 9])
    steps = np.diff(x)
    drive = steps[steps > 1e-3]
    if len(drive) == 0 or extra <= 0:
        return None
    n = int(math.ceil(extra / float(np.median(drive))))
    v = extra / n
    prefix = np.repeat(motor[:1], n, axis=0).astype(np.float64)
    rest = np.array(motor, dtype=np.float64, copy=True)
    if base_repr == "pose":
        prefix[:, 9] = motor[0, 9] + v * np.arange(n)
        prefix[:, 10:12] = motor[0, 10:12]
        rest[:, 9] += extra
    else:
        prefix[:, 9:12] = (v, 0.0, 0.0)
        prefix[0, 9:12] = 0.0            # nothing moved before the first observation
        rest[0, 9:12] = (v, 0.0, 0.0)    # the step from the prefix's last pose to the demonstration's first
    return np.concatenate([prefix, rest]).astype(np.float32), n


BASE = slice(9, 12)


def forward_travel(motor: np.ndarray, base_repr: str) -> float:
    """m the base moves forward (along its start heading) from the first to the last step of (T, 13) motor
    vectors in the model's view (odometry frame: pose, or per-step displacements)."""
    if base_repr == "pose":
        return float(motor[-1, 9] - motor[0, 9])
    return float(np.sum(motor[1:, 9]))  # base x, y, yaw in the 13-D motor vector (model view)


def extended_targets(targets: np.ndarray, motor: np.ndarray, n: int, base_repr: str, extra: float) -> np.ndarray:
    """The command targets (T, 13) of a demonstration (msarnn.data.command_targets, model view: row 0 the first
    state, row t the command sent at t − 1) for its `extended_approach` (n + T, 13) motor vectors `motor`: in
    the prefix the base is commanded where it then is (the drive is synthesised: command = the state it
    reaches), everything else as the demonstrator's first command (held); row n, the step into the
    demonstration's first state, likewise; then the demonstration's own commands, their base poses moved
    `extra` ahead in the pose view (a velocity target is a displacement and stays)."""
    if len(targets) < 2:
        raise ValueError("an extended approach's targets need a demonstration of at least 2 steps")
    held = np.asarray(targets[1], dtype=np.float64)
    lead = np.repeat(held[None], n + 1, axis=0)
    lead[:, BASE] = motor[:n + 1, BASE]
    rest = np.array(targets[1:], dtype=np.float64, copy=True)
    if base_repr == "pose":
        rest[:, 9] += extra
    return np.concatenate([lead, rest]).astype(np.float32)


def approach_frames(first: torch.Tensor, n: int, extra: float, depth: float,
                    focus: tuple[float, ...] = (), self_mask: torch.Tensor | None = None) -> torch.Tensor:
    """(n, 2, 3, H, W) float: the first frame (2, 3, H, W) as from `extra` m further back, growing back to
    scale 1 while the base drives: step i zoomed out by Z / (Z + r_i), r_i = extra · (1 − i / n), Z = `depth`
    (the object's distance along the drive), about `focus` (msarnn.augment.zoom_out; () the image centre).
    self_mask (2, 1, H, W) in [0, 1] (EpisodeData.self_mask): the robot's own body, which drives with its
    cameras, stays where the first frame shows it — only the scene around it is zoomed, the body's pixels filled
    first with the mean colour of the rest of their row (`fill_rows`) so no shrunk copy of it appears."""
    scene = first if self_mask is None else fill_rows(first, self_mask)
    out = []
    for i in range(n):
        r = extra * (1.0 - i / n)
        zoomed = zoom_out(scene[None], depth / (depth + r), None, focus)[0][0]
        if self_mask is not None:
            zoomed = self_mask * first + (1.0 - self_mask) * zoomed
        out.append(zoomed)
    return torch.stack(out)


def fill_rows(frame: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """frame (2, 3, H, W), mask (2, 1, H, W) in [0, 1] → the frame with every pixel the mask touches replaced by the
    mean colour of the untouched rest of its row (the frame's own pixel where a row is all mask)."""
    keep = (mask <= 0).to(frame.dtype)
    mask = 1.0 - keep
    weight = keep.sum(dim=-1, keepdim=True)
    mean = (frame * keep).sum(dim=-1, keepdim=True) / weight.clamp_min(1e-6)
    mean = torch.where(weight > 1e-6, mean, frame)
    return keep * frame + mask * mean
