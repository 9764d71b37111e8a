"""Videos and `view` strips get the mode the umask gives, like every other output (they were 0600:
a temporary file renamed without its mode set)."""
from __future__ import annotations

import os
import stat

import numpy as np
import pytest

from studies.video import write_mp4, write_strip


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o002, 0o664), (0o077, 0o600)])
def test_videos_and_strips_follow_the_umask(tmp_path, mask, mode):
    frames = [np.full((16, 32, 3), i * 20, np.uint8) for i in range(4)]
    old = os.umask(mask)
    try:
        paths = [write_mp4(frames, tmp_path / "v.mp4", fps=10.0), write_strip(frames, tmp_path / "s.png", every=1)]
    finally:
        os.umask(old)
    for p in paths:
        assert stat.S_IMODE(p.stat().st_mode) == mode, (p.name, oct(p.stat().st_mode))
