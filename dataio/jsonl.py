"""Append-only line logs (episodes.jsonl, attempts.jsonl, losses.csv) that survive a kill mid-line.

    with open_log(out / "episodes.jsonl", note=print) as log:   # repairs a cut-off last line first
        append_record(log, {"episode": 3, ...})                   # one JSON line, flushed and fsynced

A writer killed while writing leaves a last line without its newline. Appending to such a file glues
the next record onto the fragment, and from then on neither a reader nor a resume can parse the file.
So before anything is appended, `repair_cut_line` truncates the file to its last complete line (the
last newline) and says so in one line through `note`; the fragment's record is simply not recorded,
and the job that wrote it runs again on the resume. Complete lines are never touched: a malformed
complete line is the reader's error to report (studies.report names file and line).
"""
from __future__ import annotations

import contextlib
import json
import os
import sys
from pathlib import Path
from typing import IO, Callable, Iterator


def repair_cut_line(path: str | Path, note: Callable[[str], None] | None = None) -> int:
    """Truncate `path` to its last complete line (ending in a newline); returns the bytes removed
    (0 when the file is whole, empty or missing). `note` gets one line saying what was removed."""
    path = Path(path)
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        return 0
    if size == 0:
        return 0
    with open(path, "rb+") as f:
        f.seek(size - 1)
        if f.read(1) == b"\n":
            return 0
        # find the last newline, reading backwards in blocks (a log can be large)
        end, keep = size, 0
        while end > 0:
            start = max(0, end - 65536)
            f.seek(start)
            block = f.read(end - start)
            i = block.rfind(b"\n")
            if i >= 0:
                keep = start + i + 1
                break
            end = start
        f.truncate(keep)
        f.flush()
        os.fsync(f.fileno())
    removed = size - keep
    if note is not None:
        line_no = _count_lines(path) + 1
        note(f"{path}:{line_no}: removed a cut-off last line ({removed} bytes, a killed run's unfinished record); "
             f"its job runs again")
    return removed


def _count_lines(path: Path) -> int:
    with open(path, "rb") as f:
        return sum(block.count(b"\n") for block in iter(lambda: f.read(1 << 20), b""))


@contextlib.contextmanager
def open_log(path: str | Path, note: Callable[[str], None] | None = None, newline: str | None = None) -> Iterator[IO[str]]:
    """`path` opened for appending (text, UTF-8), after `repair_cut_line` (its note on stderr unless
    `note` is given). The one way this project appends to a log."""
    note = note or (lambda line: print(line, file=sys.stderr, flush=True))
    repair_cut_line(path, note)
    with open(path, "a", encoding="utf-8", newline=newline) as f:
        yield f


def append_record(log: IO[str], record: dict) -> None:
    """One JSON line, flushed and fsynced: once this returns, a resume sees the record."""
    log.write(json.dumps(record) + "\n")
    log.flush()
    os.fsync(log.fileno())
