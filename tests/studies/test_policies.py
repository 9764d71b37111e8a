"""The policy registry (studies.policies): a new kind is one registration; the runner names no model package."""
from __future__ import annotations

import sys
import types
from pathlib import Path

import numpy as np
import pytest

from robot_hal.loop import PolicyAction
from studies import policies

ROOT = Path(__file__).resolve().parents[2]


class _Hold:
    task = "take_kettle"

    def reset(self):
        pass

    def step(self, obs):
        return PolicyAction(np.asarray(obs.motor), {"kind": "hold"})


@pytest.fixture
def hold_kind(monkeypatch, tmp_path):
    """A kind 'hold' whose checkpoints are folders holding hold.json."""
    mod = types.ModuleType("hold_kind")
    mod.claims = lambda path: (Path(path) / "hold.json").is_file()
    mod.load = lambda path, threads=1: _Hold()
    mod.trained_task = lambda path: "take_kettle"
    monkeypatch.setitem(sys.modules, "hold_kind", mod)
    monkeypatch.setattr(policies, "KINDS", dict(policies.KINDS))
    policies.register_kind("hold", "hold_kind", first=True)
    policies._load.cache_clear()
    ckpt = tmp_path / "hold-ckpt"
    ckpt.mkdir()
    (ckpt / "hold.json").write_text("{}")
    yield ckpt
    policies._load.cache_clear()


def test_a_registered_kind_claims_its_checkpoints_and_the_runner_builds_it(hold_kind):
    assert list(policies.KINDS)[0] == "hold"
    assert policies.kind_of(hold_kind) == "hold"
    assert policies.kind_of(ROOT / "checkpoints" / "take_kettle" / "msa") == "msarnn"
    world = types.SimpleNamespace(task=types.SimpleNamespace(name="take_kettle"))
    assert isinstance(policies.make_policy(str(hold_kind), world), _Hold)
    policies.check_policy(str(hold_kind), "take_kettle")
    with pytest.raises(ValueError, match="trained on task 'take_kettle'.*is task 'place_coffee'"):
        policies.check_policy(str(hold_kind), "place_coffee")
    with pytest.raises(ValueError, match="trained on task 'take_kettle'"):
        policies.make_policy(str(hold_kind), types.SimpleNamespace(task=types.SimpleNamespace(name="place_coffee")))


def test_the_expert_needs_the_world_and_no_images():
    made = object()
    world = types.SimpleNamespace(task=types.SimpleNamespace(name="t", make_expert=lambda: made))
    assert policies.make_policy("expert", world) is made
    assert not policies.needs_images("expert") and policies.needs_images("runs/x")
    assert policies.policy_name("expert") == "expert" and policies.policy_name("runs/kettle-msa") == "kettle-msa"
    policies.check_policy("expert", "any_task")  # nothing to check


def test_an_unclaimed_path_goes_to_the_first_kind_whose_loader_says_what_is_missing(tmp_path):
    assert policies.kind_of(tmp_path) == next(iter(policies.KINDS))
    with pytest.raises(FileNotFoundError, match="checkpoint 'nowhere/at/all' not found"):
        policies.check_policy("nowhere/at/all", "take_kettle")
