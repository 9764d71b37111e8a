"""Docs that match the code: every ```bash block in README.md and docs/ marked `<!-- runnable -->`
(the line before the fence) runs as written, in a scratch folder that sees the repository's inputs
(scenarios/, configs/, checkpoints/, urdf/) and this environment as `.venv`. A command that drifted
from the CLI fails here. Marked blocks use small sizes; the test asserts some exist, so removing
the markers does not pass silently.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MARKER = re.compile(r"^<!-- runnable -->\n```bash\n(.*?)^```", re.M | re.S)
INPUTS = ("scenarios", "configs", "checkpoints", "urdf")


def runnable_blocks() -> list[tuple[str, str]]:
    out = []
    for md in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        text = md.read_text(encoding="utf-8")
        for n, m in enumerate(MARKER.finditer(text), start=1):
            line = text[: m.start()].count("\n") + 1
            out.append((f"{md.relative_to(ROOT)}:{line}", m.group(1)))
    return out


BLOCKS = runnable_blocks()


def test_the_docs_mark_runnable_blocks():
    assert len(BLOCKS) >= 2, "no block is marked <!-- runnable --> any more"
    text = "\n".join(b for _, b in BLOCKS)
    assert ".venv/bin/msarnn" in text


@pytest.mark.parametrize("where, block", BLOCKS, ids=[w for w, _ in BLOCKS])
def test_a_runnable_block_runs_as_written(where, block, tmp_path):
    for name in INPUTS:
        (tmp_path / name).symlink_to(ROOT / name)
    (tmp_path / ".venv").symlink_to(Path(sys.prefix))
    assert (tmp_path / ".venv" / "bin" / "msarnn").exists(), f"no msarnn entry point in {sys.prefix}"
    env = dict(os.environ, MSARNN_PROGRESS="0", PYTHONUNBUFFERED="1")
    proc = subprocess.run(["bash", "-euo", "pipefail", "-c", block], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, f"{where}: exit status {proc.returncode}\n--- stdout\n{proc.stdout[-3000:]}\n--- stderr\n{proc.stderr[-3000:]}"
