"""The policy registry: a policy folder's variant (or adapter kind) picks the online policy."""
import json

import numpy as np
import pytest
import torch
from conftest import tiny_model_config

from msarnn.checkpoint import CheckpointError, save_checkpoint
from msarnn.data import MotorNormalizer
from msarnn.model import MSARNN
from msarnn.policies import load_policy, policy_task, register_policy


def _msarnn_checkpoint(folder):
    torch.manual_seed(0)
    norm = MotorNormalizer(mean=np.zeros(13, np.float32), std=np.ones(13, np.float32), base_frame="start")
    return save_checkpoint(folder, MSARNN(tiny_model_config()), norm, step=1, data={"task": "take_kettle"})


def _act_checkpoint(folder):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent / "baselines"))
    from baseline_helpers import tiny_act, tiny_baseline_config

    from msarnn.baselines import build_model

    torch.manual_seed(0)
    norm = MotorNormalizer(mean=np.zeros(13, np.float32), std=np.ones(13, np.float32), base_frame="start")
    return save_checkpoint(folder, build_model(tiny_act()), norm, step=1, train_config=tiny_baseline_config("act"),
                           data={"task": "open_microwave"})


def test_the_variant_picks_the_policy_class(tmp_path):
    from msarnn.baselines.policy import ACTPolicy
    from msarnn.policy import MSARNNPolicy

    assert isinstance(load_policy(_msarnn_checkpoint(tmp_path / "m")), MSARNNPolicy)
    assert isinstance(load_policy(_act_checkpoint(tmp_path / "a")), ACTPolicy)
    assert policy_task(tmp_path / "a") == "open_microwave" and policy_task(tmp_path / "m") == "take_kettle"


def test_a_broken_checkpoint_is_named(tmp_path):
    path = _act_checkpoint(tmp_path / "a")
    meta = json.loads((path / "checkpoint.json").read_text())
    meta["model"]["chunk_size"] = 7
    (path / "checkpoint.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match="weights do not fit"):
        policy_task(path)


def test_adapter_point_for_vla_policies(tmp_path):
    folder = tmp_path / "pi0"
    folder.mkdir()
    (folder / "adapter.json").write_text(json.dumps({"kind": "pi0", "task": "take_kettle"}))
    assert policy_task(folder) == "take_kettle"
    with pytest.raises(NotImplementedError, match="pretrained vision-language weights"):
        load_policy(folder)
    sentinel = object()
    register_policy("pi0", lambda path: sentinel)
    try:
        assert load_policy(folder) is sentinel
    finally:
        from msarnn import policies

        policies.ADAPTER_LOADERS["pi0"] = policies._needs_pretrained_weights("pi0")
    (folder / "adapter.json").write_text(json.dumps({"kind": "nope"}))
    with pytest.raises(ValueError, match="registered adapters"):
        load_policy(folder)


def test_msarnn_only_tools_refuse_a_baseline_checkpoint(tmp_path):
    from msarnn.policy import MSARNNPolicy

    with pytest.raises(CheckpointError, match="is a baseline, not MSARNN"):
        MSARNNPolicy.from_checkpoint(_act_checkpoint(tmp_path / "a"), threads=None)
