"""dataio.typed_toml: type hints drive parsing; unknown keys, wrong types, ranges and missing keys are
errors naming the file and the key; what to_toml writes, from_table reads back."""
from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from dataio.typed_toml import from_table, read_toml, to_toml


class BadFile(ValueError):
    pass


@dataclass(frozen=True)
class Link:
    kind: str = field(default="none", metadata={"choices": ("none", "zmq")})
    timeout_s: float = field(default=1.0, metadata={"gt": 0})
    key: Path | None = None


@dataclass(frozen=True)
class Robot:
    rate_hz: float = field(metadata={"gt": 0})
    size: tuple[int, int] = (256, 128)
    camera: int | str = 0
    offsets: dict[str, float] = field(default_factory=dict)
    link: Link = Link()


def _load(table: dict) -> Robot:
    return from_table(Robot, table, "robot.toml:", BadFile)


def test_a_valid_table_is_typed_and_defaults_are_filled():
    r = _load({"rate_hz": 10, "size": [64, 32], "camera": "/dev/video0", "offsets": {"j1": 0.5},
               "link": {"kind": "zmq", "key": "k.pub"}})
    assert r.rate_hz == 10.0 and isinstance(r.rate_hz, float) and r.size == (64, 32) and r.camera == "/dev/video0"
    assert r.offsets == {"j1": 0.5} and r.link == Link(kind="zmq", key=Path("k.pub"))


@pytest.mark.parametrize("table, fragments", [
    ({"rate_hz": 10, "rate": 5}, ["robot.toml: unknown key 'rate'", "allowed keys", "did you mean 'rate_hz'"]),
    ({"rate_hz": "10"}, ["robot.toml: rate_hz: expected a number, got '10'"]),
    ({"rate_hz": True}, ["rate_hz: expected a number, got True"]),
    ({"rate_hz": float("nan")}, ["rate_hz: expected a finite number"]),
    ({"rate_hz": -1}, ["rate_hz: -1.0 is out of range; allowed: > 0"]),
    ({}, ["robot.toml: missing key 'rate_hz' (a number)"]),
    ({"rate_hz": 10, "size": [1, 2, 3]}, ["size: expected 2 values, got 3"]),
    ({"rate_hz": 10, "camera": 1.5}, ["camera: expected an integer or a string, got 1.5"]),
    ({"rate_hz": 10, "offsets": {"j1": "x"}}, ["offsets.j1: expected a number, got 'x'"]),
    ({"rate_hz": 10, "link": 3}, ["robot.toml: link: expected a table of keys, got 3"]),
    ({"rate_hz": 10, "link": {"kind": "can"}}, ["link.kind: 'can' is not allowed; allowed: 'none', 'zmq'"]),
    ({"rate_hz": 10, "link": {"port": 5}}, ["robot.toml: link: unknown key 'port'"]),
])
def test_bad_values_name_the_file_and_the_key(table, fragments):
    with pytest.raises(BadFile) as e:
        _load(table)
    for f in fragments:
        assert f in str(e.value), (f, str(e.value))


def test_a_file_that_is_missing_or_not_toml_is_named(tmp_path):
    with pytest.raises(BadFile, match="nope.toml: robot config not found"):
        read_toml(tmp_path / "nope.toml", BadFile, "robot config")
    (tmp_path / "bad.toml").write_text("a = = 1\n")
    with pytest.raises(BadFile, match="bad.toml: not valid TOML"):
        read_toml(tmp_path / "bad.toml", BadFile)


def test_what_to_toml_writes_reads_back():
    r = _load({"rate_hz": 20.0, "size": [64, 32], "link": {"kind": "zmq", "timeout_s": 0.5}})
    text = to_toml({"rate_hz": r.rate_hz, "size": r.size, "link": r.link})
    back = _load(tomllib.loads(text))
    assert back == r
