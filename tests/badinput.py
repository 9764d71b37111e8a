"""Helpers for the bad-input tests: small valid files to break, and running `msarnn` in-process.

Every builder writes into a folder it is given and returns the path; the tests then break one thing.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHIPPED_CKPT = ROOT / "checkpoints" / "take_kettle" / "msa"
NOMINAL = ROOT / "scenarios" / "take_kettle" / "nominal.toml"


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of `msarnn ARGV` run in this process."""
    from msarnn.cli import main

    try:
        code = main([str(a) for a in argv])
    except SystemExit as e:  # argparse
        code = e.code
    out = capsys.readouterr()
    return code, out.out, out.err


def check_cli_case(case, tmp_path: Path, capsys, monkeypatch) -> None:
    """Run one bad-input case (test_bad_input.Case) in `tmp_path`: exit status 2, one line on stderr
    holding every expected fragment, no traceback, then the case's `after` check."""
    monkeypatch.chdir(tmp_path)  # relative defaults (runs/...) land in tmp, never in the repository
    code, out, err = run_cli(case.argv(tmp_path), capsys)
    lines = err.strip().splitlines()
    assert code == 2, f"exit status {code}; stderr: {err}"
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}:\n{err}"
    assert "Traceback" not in err and "Traceback" not in out
    for fragment in case.expect:
        assert fragment in lines[0], f"{fragment!r} not in {lines[0]!r}"
    if case.after is not None:
        case.after(tmp_path)


def checkpoint(tmp: Path, name: str = "ckpt", **meta_changes) -> Path:
    """A copy of the shipped take_kettle checkpoint; `meta_changes` set (value DELETE: remove)
    top-level fields of its checkpoint.json."""
    d = tmp / name
    shutil.copytree(SHIPPED_CKPT, d)
    if meta_changes:
        meta = json.loads((d / "checkpoint.json").read_text())
        for k, v in meta_changes.items():
            if v is DELETE:
                meta.pop(k, None)
            else:
                meta[k] = v
        (d / "checkpoint.json").write_text(json.dumps(meta))
    return d


DELETE = object()


def edit_json(path: Path, fn) -> Path:
    data = json.loads(path.read_text())
    fn(data)
    path.write_text(json.dumps(data))
    return path


def truncate(path: Path, fraction: float = 0.5) -> Path:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * fraction)])
    return path


def episode(path: Path, task: str = "take_kettle", T: int = 4) -> Path:
    """A small valid episode file (dataio.dataset schema v1)."""
    from dataio.dataset import Episode, write_episode

    rng = np.random.default_rng(0)
    img = rng.integers(0, 255, (T, 8, 16, 3), dtype=np.uint8)
    motor = rng.normal(0, 0.1, (T, 13)).astype(np.float32)
    meta = {"schema_version": 1, "package_version": "test", "task": task, "seed": 1,
            "stage_names": ["grasp", "lift"], "control_rate_hz": 10.0}
    write_episode(path, Episode(img, img.copy(), motor, motor.copy(), np.zeros((T, 2), bool), meta))
    return path


def record(**changes) -> dict:
    """One valid episodes.jsonl record (studies.rollout's fields)."""
    rec = {"task": "take_kettle", "condition": "nominal", "label": "No Disturbance", "policy": "msa",
           "episode": 0, "seed": 1, "start_kind": "taught", "lateral_offset": 0.0, "stages": {"grasp": True, "lift": False},
           "success": False, "movement_distance_m": 0.5, "latency_ms": {"mean": 3.0, "std": 0.5, "n": 150},
           "refused": 0, "clipped": 2, "duration_s": 4.0, "trace": None}
    rec.update(changes)
    return rec


def episode_log(folder: Path, records: list, raw_lines: dict[int, str] | None = None) -> Path:
    """folder/episodes.jsonl of `records`; raw_lines {index: text} replaces lines by raw text."""
    folder.mkdir(parents=True, exist_ok=True)
    lines = [json.dumps(r) for r in records]
    for i, text in (raw_lines or {}).items():
        lines[i] = text
    (folder / "episodes.jsonl").write_text("".join(line + "\n" for line in lines))
    return folder


def scenario(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path
