"""Progress bars for long jobs (collect, train, sweep, demo): tqdm, and plain lines in logs.

    bar = progress(total=54, desc="collect place_coffee", initial=3, unit="ep")
    bar.update(1)
    bar.set_postfix_str("attempt 7 ok (3.1s)", refresh=False)
    bar.close()
    log_above(print, "a message")          # a line above a live bar (the bar is redrawn below it)

On a terminal: tqdm's live bar on stderr. Anywhere else (a CI log, `nohup ... > log 2>&1`): no
carriage returns and no bar characters — one line when the job starts, then at most one every
LOG_INTERVAL_S seconds, and one when it ends:

    sweep table3: 120/400 (30%) elapsed 10:02, eta 23:25, 0.20ep/s, take_kettle/nominal/MSARNN #7: ok

`disable=True` (the jobs' `quiet=`) or the environment variable MSARNN_PROGRESS=0 silences it.
"""
from __future__ import annotations

import os
import sys
from typing import Callable, TextIO

from tqdm import tqdm

LOG_INTERVAL_S = 60.0
PLAIN_FORMAT = "{desc}: {n_fmt}/{total_fmt} ({percentage:.0f}%) elapsed {elapsed}, eta {remaining}, {rate_fmt}{postfix}"


class _Discard:
    """Where a log-mode bar's own terminal writes ('\\r', the final '\\n') go."""

    def write(self, s: str) -> int:
        return len(s)

    def flush(self) -> None:
        pass


class LogLines(tqdm):
    """tqdm that prints whole lines to `stream` (at most one per `mininterval` s) for non-terminals."""

    def __init__(self, *args, stream: TextIO, **kwargs) -> None:
        self._stream = stream
        kwargs.setdefault("mininterval", LOG_INTERVAL_S)
        kwargs.setdefault("bar_format", PLAIN_FORMAT)
        super().__init__(*args, file=_Discard(), dynamic_ncols=False, ncols=None, **kwargs)

    def __del__(self) -> None:
        self.disable = True  # a bar abandoned by a job that raised: no last line at garbage collection

    def display(self, msg: str | None = None, pos: int | None = None) -> bool:
        if msg == "":  # tqdm clearing its line: nothing to clear in a log
            return True
        self._stream.write((self.__str__() if msg is None else msg).rstrip() + "\n")
        self._stream.flush()
        return True


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def progress(total: int, desc: str, *, initial: int = 0, unit: str = "it", disable: bool = False,
             stream: TextIO | None = None) -> tqdm:
    """A bar counting `initial`..`total` on `stream` (default stderr): live on a terminal, log lines elsewhere."""
    stream = sys.stderr if stream is None else stream
    disable = disable or os.environ.get("MSARNN_PROGRESS", "1") == "0"
    if _isatty(stream):
        return tqdm(total=total, desc=desc, initial=initial, unit=unit, file=stream, disable=disable,
                    dynamic_ncols=True, smoothing=0.1)
    return LogLines(total=total, desc=desc, initial=initial, unit=unit, disable=disable, stream=stream)


def log_above(log: Callable[[str], None], msg: str) -> None:
    """Call `log(msg)` with live bars on stdout/stderr cleared first and redrawn after."""
    with tqdm.external_write_mode():
        log(msg)
