import csv
from dataclasses import replace

import pytest
import torch
from baseline_helpers import tiny_baseline_config, write_msa_checkpoint
from conftest import write_synthetic_dataset

from msarnn.baselines.train import train
from msarnn.checkpoint import CheckpointError, load_checkpoint, step_checkpoints
from msarnn.config import ConfigError


@pytest.fixture
def data_dir(tmp_path):
    return write_synthetic_dataset(tmp_path / "data", n=4, T=12)


def _rows(run):
    with open(run / "losses.csv") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("variant", ["act", "act_ap", "dp"])
def test_training_writes_a_checkpoint_in_the_shared_format(variant, data_dir, tmp_path):
    msa = write_msa_checkpoint(tmp_path / "msa") if variant == "act_ap" else ""
    final = train(tiny_baseline_config(variant, steps=4, msa_checkpoint=msa), data_dir, tmp_path / "run", log=lambda m: None)
    ckpt = load_checkpoint(final)
    assert ckpt.step == 4 and ckpt.meta["variant"] == variant and ckpt.normalizer.base_frame == "start"
    assert ckpt.meta["task"] == "synthetic" and (tmp_path / "run" / "config.toml").is_file()
    model = ckpt.build_model()                       # the weights fit the architecture the description names
    again = load_checkpoint(final).build_model()
    assert all(torch.equal(a, b) for a, b in zip(model.state_dict().values(), again.state_dict().values()))
    assert {r["split"] for r in _rows(tmp_path / "run")} == {"train", "val"}


def test_act_ap_copies_the_msa_from_the_msarnn_checkpoint(data_dir, tmp_path):
    msa = write_msa_checkpoint(tmp_path / "msa")
    final = train(tiny_baseline_config("act_ap", steps=2, msa_checkpoint=msa), data_dir, tmp_path / "run", log=lambda m: None)
    model = load_checkpoint(final).build_model()
    source = load_checkpoint(msa).state_dict
    for k, v in model.msa.state_dict().items():
        assert torch.equal(v, source["encoder." + k]), k
    with pytest.raises(ConfigError, match="act_ap needs"):
        train(tiny_baseline_config("act_ap", steps=2), data_dir, tmp_path / "run2", log=lambda m: None)


@pytest.mark.parametrize("variant", ["act", "dp"])
def test_killed_and_resumed_run_equals_an_uninterrupted_run(variant, data_dir, tmp_path):
    cfg = tiny_baseline_config(variant, steps=6, lr_schedule="constant")  # the schedule then ignores `steps`
    full = load_checkpoint(train(cfg, data_dir, tmp_path / "full", log=lambda m: None))
    train(replace(cfg, optim=replace(cfg.optim, steps=3)), data_dir, tmp_path / "part", log=lambda m: None)
    resumed = load_checkpoint(train(cfg, data_dir, tmp_path / "part", log=lambda m: None))
    assert resumed.step == 6
    for k, v in full.state_dict.items():
        assert torch.equal(v, resumed.state_dict[k]), k


def test_same_seed_same_run_other_seed_other_run(data_dir, tmp_path):
    cfg = tiny_baseline_config("act", steps=2)
    a = load_checkpoint(train(cfg, data_dir, tmp_path / "a", log=lambda m: None)).state_dict
    b = load_checkpoint(train(cfg, data_dir, tmp_path / "b", log=lambda m: None)).state_dict
    c = load_checkpoint(train(replace(cfg, run=replace(cfg.run, seed=4)), data_dir, tmp_path / "c",
                              log=lambda m: None)).state_dict
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert any(not torch.equal(a[k], c[k]) for k in a)


def test_resume_refuses_a_different_architecture(data_dir, tmp_path):
    cfg = tiny_baseline_config("act", steps=2)
    train(cfg, data_dir, tmp_path / "run", log=lambda m: None)
    other = replace(cfg, model=replace(cfg.model, chunk_size=4), optim=replace(cfg.optim, steps=4))
    with pytest.raises(ConfigError, match="model.chunk_size"):
        train(other, data_dir, tmp_path / "run", log=lambda m: None)
    with pytest.raises(CheckpointError, match="already holds"):
        train(cfg, data_dir, tmp_path / "run", resume="never", log=lambda m: None)
    assert len(step_checkpoints(tmp_path / "run")) >= 1


def test_cli_dispatches_baseline_variants(data_dir, tmp_path):
    from msarnn.cli import main

    cfg_file = tmp_path / "tiny.toml"
    from msarnn.baselines.config import config_to_toml

    cfg_file.write_text('variant = "dp"\n' + config_to_toml(tiny_baseline_config("dp", steps=2)))
    assert main(["train", "--data", str(data_dir), "--out", str(tmp_path / "run"), "--config", str(cfg_file)]) == 0
    assert load_checkpoint(tmp_path / "run").meta["variant"] == "dp"
    assert main(["train", "--data", str(data_dir), "--out", str(tmp_path / "run"), "--steps", "3"]) == 0  # resumes
    assert load_checkpoint(tmp_path / "run").step == 3
