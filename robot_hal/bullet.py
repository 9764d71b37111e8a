"""PyBullet without its start-up chatter: every error a user sees starts with the error.

    from robot_hal.bullet import connect
    client = connect()            # a pybullet_utils BulletClient (DIRECT; gui=True for a window)

PyBullet's C library prints "pybullet build time: ..." to standard error when the module is first
imported and "argv[0]=" to standard output on every connect (file descriptors 2 and 1, below
Python's sys.stderr / sys.stdout). `quiet_fd(fd)` points that descriptor at the null device around
the one call, after flushing Python's and C's buffers so nothing else is lost or reordered. The
twin's modules import PyBullet through this module first (`from robot_hal.bullet import pybullet`
in sim/world.py and robot_hal/pybullet_robot.py; sim/tasks/__init__.py before any task module), so
the build-time line never appears; modules that need no physics (kinematics, datasets) still do
not load PyBullet at all.
"""
from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from typing import Iterator


def _flush_c_stdio() -> None:
    try:
        ctypes.CDLL(None).fflush(None)  # all C stdio streams (POSIX)
    except (OSError, AttributeError, TypeError):  # no C library handle (e.g. Windows): nothing buffered to lose
        pass


@contextlib.contextmanager
def quiet_fd(fd: int) -> Iterator[None]:
    """Discard what C code writes to file descriptor `fd` (1: stdout, 2: stderr) inside the block."""
    try:
        saved = os.dup(fd)
    except OSError:  # no such descriptor (embedded interpreters): nothing to silence
        yield
        return
    for stream in (sys.stdout, sys.stderr):
        if stream is not None:
            stream.flush()
    _flush_c_stdio()
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        yield
    finally:
        _flush_c_stdio()  # what C buffered inside the block goes to the null device, not later to the terminal
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)


with quiet_fd(2):
    import pybullet  # noqa: E402  (prints its build time on first import)
    from pybullet_utils import bullet_client  # noqa: E402


def connect(gui: bool = False) -> bullet_client.BulletClient:
    """A new BulletClient of its own (DIRECT, or GUI with a window), without the "argv[0]=" line."""
    with quiet_fd(1):
        return bullet_client.BulletClient(connection_mode=pybullet.GUI if gui else pybullet.DIRECT)
