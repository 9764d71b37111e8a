"""Atomic file writes: a killed job leaves the old file or the new one, never half of one.

    with atomic_file("data/x/episode_000001.npz") as f:   # a binary file object in the same folder
        np.savez_compressed(f, ...)
    atomic_write_bytes(path, data); atomic_write_text(path, text)

The data goes to a temporary file beside the target, is flushed and fsync'ed, then renamed over the
target (os.replace is atomic on one filesystem); on any error the temporary file is removed.
The file gets the mode an ordinary `open(path, "w")` would give (0666 less the umask), not the
0600 of a temporary file.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import IO, Iterator


def current_umask() -> int:
    """The process umask (read by setting it and setting it back; os has no plain getter)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def apply_umask(path: str | Path, directory: bool = False) -> None:
    """Give `path` the mode a plain open()/mkdir() would: 0666 (file) or 0777 (folder) less the umask."""
    os.chmod(path, (0o777 if directory else 0o666) & ~current_umask())


@contextlib.contextmanager
def atomic_file(path: str | Path) -> Iterator[IO[bytes]]:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~current_umask())
        with os.fdopen(fd, "wb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    with atomic_file(path) as f:
        f.write(data)


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))
