"""Stage 3 (the whole model fine-tuned after stage 2) inside `msarnn train`: what it trains, its
numbering, records and pruning, resume, continuing a finished staged run, and its config."""
from __future__ import annotations

import json
from dataclasses import replace

import pytest
import torch

from msarnn import checkpoint as ckpt_io
from msarnn.config import ConfigError, StageThreeConfig, StageTwoConfig, apply_dict, validate
from msarnn.online import train_bf16
from msarnn.train import train

from conftest import tiny_train_config, write_synthetic_dataset


def config(stage3_steps=3):
    cfg = tiny_train_config(steps=4)
    return replace(cfg, stage2=StageTwoConfig(steps=4, batch_size=2, copies=1, checkpoint_every=2, val_every=2,
                                              warmup_steps=1),
                   stage3=StageThreeConfig(steps=stage3_steps, batch_size=2, checkpoint_every=2, val_every=2,
                                           warmup_steps=1))


def weights(path):
    return ckpt_io.load_checkpoint(path).state_dict


def quiet(**kw):
    return dict(quiet=True, log=lambda m: None, **kw)


@pytest.fixture
def data(tmp_path):
    return write_synthetic_dataset(tmp_path / "data", n=6)


def test_stage3_fine_tunes_the_whole_model_after_stage2(data, tmp_path):
    run = tmp_path / "run"
    result = train(config(), data, run, **quiet())
    assert result.steps == 11 and result.checkpoint.name == "step_00000011"
    s2, s3 = weights(ckpt_io.step_dir(run, 8)), weights(result.checkpoint)
    enc = [k for k in s2 if k.startswith("encoder.") and s2[k].is_floating_point()]
    assert any(not torch.equal(s2[k], s3[k]) for k in enc)             # the encoder trains again
    assert any(not torch.equal(s2[k], s3[k]) for k in s2 if k.startswith("hlstm."))
    stages = json.loads((run / "stages.json").read_text())
    assert stages["stage3"]["updates"] == 3 and stages["stage3"]["val"]["motor"] > 0
    meta = ckpt_io.load_checkpoint(result.checkpoint).meta
    assert meta["metrics"]["stage"] == 3 and meta["train_config"]["stage3"]["steps"] == 3
    names = sorted(p.name for p in (run / "checkpoints").iterdir())    # both stage ends survive pruning
    assert {"step_00000004", "step_00000008", "step_00000011"} <= set(names)
    # the online policy runs a stage-3 encoder in stage 1's precision, a stage-2 one in the cache's
    assert train_bf16(meta) == meta["train_config"]["run"]["bf16"]


class Stop(Exception):
    pass


def test_stage3_resumes_and_continues_a_finished_staged_run(data, tmp_path):
    whole = train(config(), data, tmp_path / "whole", **quiet())

    def stop_at(done, metrics):
        if done == 10:  # after stage 3's checkpoint at step 10
            raise Stop

    with pytest.raises(Stop):
        train(config(), data, tmp_path / "cut", **quiet(on_step=stop_at))
    resumed = train(config(), data, tmp_path / "cut", **quiet())
    assert resumed.resumed_from == 10
    a, b = weights(whole.checkpoint), weights(resumed.checkpoint)
    assert all(torch.equal(a[k], b[k]) for k in a)
    # a run that ended at stage 2, resumed with stage 3 asked for, continues into it: the same model
    two = train(config(stage3_steps=0), data, tmp_path / "two", **quiet())
    assert two.steps == 8
    more = train(config(), data, tmp_path / "two", **quiet(resume="require"))
    assert more.resumed_from == 8 and more.steps == 11
    c = weights(more.checkpoint)
    assert all(torch.equal(a[k], c[k]) for k in a)
    # once stage 3 has begun its settings are the run's
    with pytest.raises(ConfigError, match=r"stage3.lr: checkpoint 0.0001, now 0.001"):
        train(replace(config(), stage3=replace(config().stage3, lr=1e-3)), data, tmp_path / "cut", **quiet())


def test_stage3_config_is_validated():
    with pytest.raises(ConfigError, match=r"\[stage3\] steps must be ≥ 0"):
        validate(apply_dict(tiny_train_config(), {"stage3": {"steps": -1}}))
    with pytest.raises(ConfigError, match=r"\[stage3\] steps > 0 needs \[stage2\] steps ≥ 1"):
        validate(apply_dict(tiny_train_config(), {"stage3": {"steps": 5}}))
    with pytest.raises(ConfigError, match=r"\[stage3\] window must be 0"):
        validate(apply_dict(tiny_train_config(), {"stage3": {"window": 2}}))
    with pytest.raises(ConfigError, match="lrr"):
        apply_dict(tiny_train_config(), {"stage3": {"lrr": 4}})
