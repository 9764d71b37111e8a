"""Bad input, told as one line: the error type every reader of a user's file or option raises.

    raise InputError(f"{path}:{line}: field 'episode': expected an integer >= 0, got 'x'")
    check_finite(x, where="lighting.intensity")           # InputError for NaN / inf
    data = read_text_utf8(path, InputError)                 # not found / unreadable / not UTF-8

The contract (docs/bad-input.md): the message names the file or the option, the field, and what
is allowed. The command line (`msarnn.cli`) prints such an error as one line on stderr and exits
with status 2, no traceback (`msarnn --debug ...` shows it). The older per-format errors
(ScenarioError, ConfigError, CheckpointError, DatasetError, UrdfError) keep their names and follow
the same contract; `InputError` is for the readers that had none (episode logs, traces, collection
folders, output folders).
"""
from __future__ import annotations

import math
from pathlib import Path


class InputError(ValueError):
    """A user's file or option is invalid; str() names the file/option, the field and what is allowed."""


def read_text_utf8(path: str | Path, error: type[Exception] = InputError, what: str = "file") -> str:
    """The file's text; a missing, unreadable or non-UTF-8 file raises `error(message)` naming it."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise error(f"{path}: {what} not found") from None
    except IsADirectoryError:
        raise error(f"{path}: is a folder, expected a {what}") from None
    except OSError as e:
        raise error(f"{path}: cannot read {what} ({e.strerror or e})") from None
    return decode_utf8(data, path, error)


def decode_utf8(data: bytes, path: str | Path, error: type[Exception] = InputError) -> str:
    """`data` as text; bytes that are not UTF-8 raise `error("PATH: not UTF-8 text at line L ...")`."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise error(f"{path}: {utf8_problem(data, e)}") from None


def utf8_problem(data: bytes, e: UnicodeDecodeError) -> str:
    line = data[:e.start].count(b"\n") + 1
    return f"not UTF-8 text at line {line} (byte 0x{data[e.start]:02x} at offset {e.start}); save the file as UTF-8"


def is_finite_number(v) -> bool:
    """A real number (not a bool) that is finite as a float (a 400-digit integer is not)."""
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


def check_finite(v, where: str, error: type[Exception] = InputError) -> float:
    """`v` as a float when it is a finite number (not a bool); else `error` naming `where`."""
    if not is_finite_number(v):
        raise error(f"{where}: expected a finite number, got {v!r}")
    return float(v)
