"""The baselines and the adapter point in the runner's registry (studies.policies)."""
import json

import numpy as np
import pytest
import torch
from baseline_helpers import tiny_act, tiny_baseline_config
from conftest import tiny_model_config

from msarnn.baselines import build_model
from msarnn.checkpoint import CheckpointError, save_checkpoint
from msarnn.data import MotorNormalizer
from msarnn.model import MSARNN
from studies.policies import check_policy, kind_of, load_policy

NORM = MotorNormalizer(mean=np.zeros(13, np.float32), std=np.ones(13, np.float32), base_frame="start")


def _act(folder):
    torch.manual_seed(0)
    return save_checkpoint(folder, build_model(tiny_act()), NORM, step=1, train_config=tiny_baseline_config("act"),
                           data={"task": "open_microwave"})


def _msa(folder):
    torch.manual_seed(0)
    return save_checkpoint(folder, MSARNN(tiny_model_config()), NORM, step=1, data={"task": "take_kettle"})


def test_the_variant_picks_the_kind_and_the_policy(tmp_path):
    from msarnn.baselines.policy import ACTPolicy
    from msarnn.policy import MSARNNPolicy

    act, msa = _act(tmp_path / "a"), _msa(tmp_path / "m")
    assert kind_of(act) == "baselines" and kind_of(msa) == "msarnn"
    assert isinstance(load_policy(str(act)), ACTPolicy) and isinstance(load_policy(str(msa)), MSARNNPolicy)
    check_policy(str(act), "open_microwave")
    with pytest.raises(ValueError, match="trained on task 'open_microwave'"):
        check_policy(str(act), "take_kettle")


def test_a_broken_baseline_checkpoint_is_named(tmp_path):
    path = _act(tmp_path / "a")
    meta = json.loads((path / "checkpoint.json").read_text())
    meta["model"]["chunk_size"] = 7
    (path / "checkpoint.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match="weights do not fit"):
        check_policy(str(path), "open_microwave")


def test_msarnn_only_tools_refuse_a_baseline_checkpoint(tmp_path):
    from msarnn.policy import MSARNNPolicy

    with pytest.raises(CheckpointError, match="is a baseline, not MSARNN"):
        MSARNNPolicy.from_checkpoint(_act(tmp_path / "a"), threads=None)


def test_adapter_point_for_vla_policies(tmp_path):
    from msarnn import adapters

    folder = tmp_path / "pi0"
    folder.mkdir()
    (folder / "adapter.json").write_text(json.dumps({"kind": "pi0", "task": "take_kettle"}))
    assert kind_of(folder) == "adapter"
    check_policy(str(folder), "take_kettle")
    with pytest.raises(NotImplementedError, match="pretrained vision-language weights"):
        adapters.load(folder)
    sentinel = object()
    adapters.register_adapter("pi0", lambda path: sentinel)
    try:
        assert adapters.load(folder) is sentinel
    finally:
        adapters.LOADERS["pi0"] = adapters._needs_pretrained_weights("pi0")
    (folder / "adapter.json").write_text(json.dumps({"kind": "nope"}))
    with pytest.raises(adapters.AdapterError, match="registered adapters"):
        check_policy(str(folder), "take_kettle")
