"""Fingerprints: short content hashes that say what produced a record, so a resume can check it.

    value_fingerprint({"task": "take_kettle", "seed": 7})   # 'sha256:3f0c…' of the canonical JSON
    file_fingerprint("scenarios/sweeps/ci.toml")            # of the file's bytes
    folder_fingerprint("checkpoints/take_kettle/msa", ignore=("MODEL_CARD.md",))   # names + bytes
    dataset_fingerprint("data/take_kettle")                  # episode file names + bytes
    fingerprint_differences({"policy": a}, {"policy": b})    # ["policy: sha256:… then, sha256:… now"]

A fingerprint is "sha256:" and the first 16 hex digits (64 bits: enough to tell two runs' inputs
apart, short enough for a message). What each record carries, and who checks it: docs/scenarios.md
("Fingerprints") — a sweep or eval record holds its policy's, its scenario episode's and its study
file's; collection, DAgger and training keep theirs in their settings and checkpoints.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Iterable

PREFIX = "sha256:"
DIGITS = 16


def _short(h: "hashlib._Hash") -> str:
    return PREFIX + h.hexdigest()[:DIGITS]


def value_fingerprint(value: Any) -> str:
    """Of a JSON-able value, canonical (sorted keys, no spaces): equal values, equal fingerprints."""
    text = json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)
    return _short(hashlib.sha256(text.encode("utf-8")))


def _update_file(h, path: Path) -> None:
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)


def file_fingerprint(path: str | Path) -> str:
    """Of a file's bytes."""
    h = hashlib.sha256()
    _update_file(h, Path(path))
    return _short(h)


def files_fingerprint(files: Iterable[Path], root: Path) -> str:
    """Of several files: each one's name relative to `root`, size and bytes, in sorted order."""
    h = hashlib.sha256()
    for f in sorted(Path(p) for p in files):
        h.update(f"{f.relative_to(root).as_posix()}\0{f.stat().st_size}\0".encode("utf-8"))
        _update_file(h, f)
    return _short(h)


def folder_fingerprint(folder: str | Path, ignore: Iterable[str] = ()) -> str:
    """Of the regular files directly in `folder` (not sub-folders), except the names in `ignore`."""
    folder, skip = Path(folder), set(ignore)
    return files_fingerprint((p for p in folder.iterdir() if p.is_file() and p.name not in skip), folder)


def dataset_fingerprint(data_dir: str | Path, pattern: str = "episode_*.npz") -> str:
    """Of a dataset folder's episode files (names and bytes; a folder without them, e.g. a LeRobot
    dataset: every file under it): another dataset, or an episode added, removed or rewritten, gives
    another fingerprint."""
    data_dir = Path(data_dir)
    files = [p for p in data_dir.glob(pattern) if p.is_file()] or [p for p in data_dir.rglob("*") if p.is_file()]
    return files_fingerprint(files, data_dir)


def fingerprint_differences(then: dict, now: dict) -> list[str]:
    """"key: THEN then, NOW now" for every key whose value differs (a key missing on one side: '(none)')."""
    out = []
    for k in dict.fromkeys([*then, *now]):
        a, b = then.get(k), now.get(k)
        if a != b:
            out.append(f"{k}: {'(none)' if a is None else a} then, {'(none)' if b is None else b} now")
    return out


def project_version() -> str:
    """The installed project's version ("0+unknown" from a bare source tree): what an expert's
    behaviour is pinned to, since the expert is code, not a file."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("stereo-msarnn")
    except PackageNotFoundError:
        return "0+unknown"
