"""Command-line value types: each rejects a bad value with a message that says what is allowed.

    p.add_argument("--episodes", type=count(1), ...)        # "-3 is not allowed; allowed: an integer >= 1"
    p.add_argument("--start-distance", type=number(0.0, 2.0, " m"))

argparse turns the message into `msarnn collect: error: argument --episodes: ...` (one line, exit
status 2; see msarnn.cli).
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

from dataio.errors import InputError

INT64_MAX = 2**63 - 1


def count(lo: int, hi: int = INT64_MAX):
    """An integer in lo..hi (no floats, no bools)."""
    allowed = f"an integer >= {lo}" if hi == INT64_MAX else f"an integer in {lo}..{hi}"

    def parse(text: str) -> int:
        try:
            v = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer; allowed: {allowed}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{text} is not allowed; allowed: {allowed}")
        return v

    parse.__name__ = "integer"
    return parse


def number(lo: float, hi: float, unit: str = ""):
    """A finite number in lo..hi (NaN and inf are refused)."""
    allowed = f"a number in {lo:g}..{hi:g}{unit}"

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number; allowed: {allowed}") from None
        if not (math.isfinite(v) and lo <= v <= hi):
            raise argparse.ArgumentTypeError(f"{text} is not allowed; allowed: {allowed}")
        return v

    parse.__name__ = "number"
    return parse


def names(text: str) -> list[str]:
    """A comma-separated list of at least one non-empty name."""
    out = [n.strip() for n in text.split(",") if n.strip()]
    if not out:
        raise argparse.ArgumentTypeError(f"{text!r} names nothing; allowed: one or more names, comma-separated")
    return out


def sub_parser(subparsers, name: str, help: str, example: str) -> argparse.ArgumentParser:
    """One command's parser: its help line, the same as description, and an example as epilog."""
    return subparsers.add_parser(  # help is %-formatted by argparse, the description is not
        name, help=help.replace("%", "%%"), description=help, epilog=f"example:\n  {example}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def check_new_file(path: Path, option: str, overwrite: bool) -> None:
    """Refuse to replace an existing file unless --overwrite was given."""
    if path.is_dir():
        raise InputError(f"{option} {path}: is a folder; allowed: a file name")
    if path.exists() and not overwrite:
        raise FileExistsError(f"{option} {path} exists; pass --overwrite to replace it, or choose another {option}")
