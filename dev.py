#!/usr/bin/env python3
"""Set up the project in ./.venv (once) and run its main job or its tests.

    python3 dev.py demo     # set up, then run `msarnn demo` on the headless twin
    python3 dev.py test     # set up, then run the test suite
    python3 dev.py msarnn ARGS...   # set up, then run any msarnn subcommand

Only Python (3.11+) must be installed beforehand. The set-up installs the package in editable mode with
the versions pinned in constraints.txt (torch 2.13.0, CPU build); it re-runs only when pyproject.toml or
constraints.txt change.
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
STAMP = VENV / ".setup-stamp"


def _fingerprint() -> str:
    h = hashlib.sha256()
    for name in ("pyproject.toml", "constraints.txt"):
        h.update((ROOT / name).read_bytes())
    return h.hexdigest()


def setup() -> None:
    if STAMP.exists() and STAMP.read_text() == _fingerprint():
        return
    if not (BIN / "python").exists():
        print(f"[dev] creating {VENV}", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    pip = [str(BIN / "python"), "-m", "pip", "install", "--disable-pip-version-check", "-q"]
    print("[dev] installing the package and its pinned dependencies", flush=True)
    subprocess.run(pip + ["-c", str(ROOT / "constraints.txt"), "-e", f"{ROOT}[test]"], check=True)
    STAMP.write_text(_fingerprint())


def main(argv: list[str]) -> int:
    if not argv or argv[0] in {"-h", "--help"}:
        print(__doc__)
        return 0 if argv else 2
    setup()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    cmd, rest = argv[0], argv[1:]
    if cmd == "demo":
        args = [str(BIN / "msarnn"), "demo", *rest]
    elif cmd == "test":
        args = [str(BIN / "python"), "-m", "pytest", "-q", *rest]
    elif cmd == "msarnn":
        args = [str(BIN / "msarnn"), *rest]
    else:
        print(f"dev.py: unknown command {cmd!r}; allowed: demo, test, msarnn", file=sys.stderr)
        return 2
    return subprocess.run(args, cwd=ROOT, env=env).returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
