"""dataio.jsonl: a log whose last line a kill cut off is repaired before anything is appended."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from dataio.jsonl import append_record, open_log, repair_cut_line


def test_a_cut_off_last_line_is_removed_and_said_in_one_line(tmp_path):
    log = tmp_path / "episodes.jsonl"
    log.write_bytes(b'{"a": 1}\n{"a": 2}\n{"a": 3, "b": [1, 2')
    notes = []
    assert repair_cut_line(log, notes.append) == len(b'{"a": 3, "b": [1, 2')
    assert log.read_bytes() == b'{"a": 1}\n{"a": 2}\n'
    assert len(notes) == 1 and "\n" not in notes[0] and f"{log}:3: removed a cut-off last line" in notes[0]


@pytest.mark.parametrize("data", [b"", b'{"a": 1}\n', b'{"a": 1}\n{"bad json but complete\n'])
def test_a_whole_file_is_left_alone(tmp_path, data):
    log = tmp_path / "x.jsonl"
    log.write_bytes(data)
    notes = []
    assert repair_cut_line(log, notes.append) == 0 and log.read_bytes() == data and notes == []
    assert repair_cut_line(tmp_path / "missing.jsonl", notes.append) == 0 and notes == []


def test_a_file_of_one_cut_line_becomes_empty_and_a_long_log_is_cut_at_its_last_newline(tmp_path):
    one = tmp_path / "one.jsonl"
    one.write_bytes(b'{"partial": ')
    repair_cut_line(one)
    assert one.read_bytes() == b""
    long = tmp_path / "long.jsonl"
    body = b"".join(json.dumps({"i": i, "pad": "x" * 500}).encode() + b"\n" for i in range(400))  # > one 64 KiB block
    long.write_bytes(body + b'{"i": 400, "pad": "' + b"x" * 100_000)
    repair_cut_line(long)
    assert long.read_bytes() == body


def test_open_log_appends_after_the_repair(tmp_path, capsys):
    log = tmp_path / "a.jsonl"
    log.write_bytes(b'{"a": 1}\n{"a": 2')
    with open_log(log) as f:
        append_record(f, {"a": 3})
    assert [json.loads(line) for line in log.read_text().splitlines()] == [{"a": 1}, {"a": 3}]
    assert "removed a cut-off last line" in capsys.readouterr().err


WRITER = """
import sys, time
from dataio.jsonl import append_record, open_log
with open_log(sys.argv[1]) as f:
    append_record(f, {"episode": 0, "ok": True})
    line = '{"episode": 1, "pad": "' + "x" * 100000 + '"}\\n'
    for ch in line:             # one character at a time, flushed: the kill lands mid-line
        f.write(ch); f.flush()
        time.sleep(0.0001)
"""


def test_a_writer_killed_mid_line_leaves_a_log_that_the_next_append_repairs(tmp_path):
    log = tmp_path / "episodes.jsonl"
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(log)])
    deadline = time.monotonic() + 60
    while (not log.exists() or log.stat().st_size < 200) and time.monotonic() < deadline:
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    data = log.read_bytes()
    assert not data.endswith(b"\n") and data.count(b"\n") == 1, "the kill did not land mid-line"
    with open_log(log, note=lambda line: None) as f:
        append_record(f, {"episode": 1, "ok": True})
    assert [json.loads(line)["episode"] for line in log.read_text().splitlines()] == [0, 1]
