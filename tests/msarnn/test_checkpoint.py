import json

import numpy as np
import pytest
import torch
from conftest import tiny_model_config, tiny_train_config

from msarnn.checkpoint import (CheckpointError, load_checkpoint, load_optimizer_state, load_weights, prune_checkpoints,
                               save_checkpoint, step_checkpoints, step_dir)
from msarnn.data import MotorNormalizer
from msarnn.model import MSARNN


def _norm():
    return MotorNormalizer(mean=np.linspace(-1, 1, 13).astype(np.float32), std=np.full(13, 0.5, np.float32))


def _trained_model(variant="msa"):
    torch.manual_seed(0)
    model = MSARNN(tiny_model_config(variant))
    # A few training-mode passes so BatchNorm running statistics differ from their defaults.
    with torch.no_grad():
        for _ in range(3):
            model(torch.rand(2, 3, 3, 16, 32), torch.rand(2, 3, 3, 16, 32), torch.randn(2, 3, 13))
    return model.eval()


def test_round_trip_gives_identical_outputs_and_a_self_describing_json(tmp_path):
    model = _trained_model()
    path = save_checkpoint(tmp_path / "ck", model, _norm(), step=42, train_config=tiny_train_config())
    ckpt = load_checkpoint(path)
    again = ckpt.build_model()
    x = (torch.rand(1, 4, 3, 16, 32), torch.rand(1, 4, 3, 16, 32), torch.randn(1, 4, 13))
    with torch.no_grad():
        a, _ = model(*x)
        b, _ = again(*x)
    assert torch.equal(a.pred_motor, b.pred_motor) and torch.equal(a.points_left, b.points_left)
    meta = json.loads((path / "checkpoint.json").read_text())
    assert meta["variant"] == "msa" and meta["image_size"] == [16, 32] and meta["num_points"] == 3
    assert meta["hidden"] == {"point": 12, "motor": 16, "high": 40} and meta["step"] == 42
    assert meta["recipe"] == "cpu" and meta["package_version"]
    assert np.allclose(meta["normalization"]["mean"], _norm().mean)
    assert not list(tmp_path.glob("*.tmp-*"))


def test_wrong_variant_or_shape_is_a_clear_error_naming_both(tmp_path):
    path = save_checkpoint(tmp_path / "ck", _trained_model("sa"), _norm(), step=1)
    with pytest.raises(CheckpointError, match="variant 'sa' but variant 'msa' was requested"):
        load_checkpoint(path, expect_variant="msa")
    ckpt = load_checkpoint(path)
    with pytest.raises(CheckpointError, match="variant: checkpoint has 'sa', the model has 'msa'"):
        load_weights(MSARNN(tiny_model_config("msa")), ckpt)
    with pytest.raises(CheckpointError, match=r"image_height: checkpoint has 16, the model has 32"):
        load_weights(MSARNN(tiny_model_config("sa", H=32, W=32)), ckpt)


def test_optimizer_state_round_trip(tmp_path):
    model = _trained_model().train()
    opt = torch.optim.Adam(model.parameters(), lr=1e-3, weight_decay=1e-5)
    out, _ = model(torch.rand(1, 3, 3, 16, 32), torch.rand(1, 3, 3, 16, 32), torch.randn(1, 3, 13))
    out.pred_motor.sum().backward()
    opt.step()
    path = save_checkpoint(tmp_path / "ck", model, _norm(), step=1, optimizer=opt)
    opt2 = torch.optim.Adam(MSARNN(tiny_model_config()).parameters(), lr=5.0)
    load_optimizer_state(path, opt2)
    s1, s2 = opt.state_dict(), opt2.state_dict()
    assert s2["param_groups"][0]["lr"] == 1e-3
    for k in s1["state"]:
        for name in ("exp_avg", "exp_avg_sq", "step"):
            assert torch.equal(torch.as_tensor(s1["state"][k][name]), torch.as_tensor(s2["state"][k][name]))


def test_run_folder_resolves_to_the_newest_checkpoint_and_pruning_keeps_the_last(tmp_path):
    model = _trained_model()
    for s in (2, 4, 6):
        save_checkpoint(step_dir(tmp_path, s), model, _norm(), step=s)
    (tmp_path / "checkpoints" / "step_00000008.tmp-junk").mkdir()  # a killed save
    assert [p.name for p in step_checkpoints(tmp_path)] == ["step_00000002", "step_00000004", "step_00000006"]
    assert load_checkpoint(tmp_path).step == 6
    prune_checkpoints(tmp_path, keep=2)
    assert [p.name for p in step_checkpoints(tmp_path)] == ["step_00000004", "step_00000006"]
    assert not (tmp_path / "checkpoints" / "step_00000008.tmp-junk").exists()
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        load_checkpoint(tmp_path / "nowhere")


def test_a_model_with_a_chunk_head_round_trips_and_its_policy_acts_on_the_next_step(tmp_path):
    from dataclasses import replace

    from msarnn.policy import MSARNNPolicy

    torch.manual_seed(0)
    cfg = tiny_train_config()
    cfg = replace(cfg, model=replace(cfg.model, chunk_horizon=5), optim=replace(cfg.optim, chunk_weight=1.0))
    model = MSARNN(cfg.model).eval()
    path = save_checkpoint(tmp_path / "ck", model, _norm(), step=1, train_config=cfg)
    again = load_checkpoint(path).build_model()
    x = (torch.rand(1, 4, 3, 16, 32), torch.rand(1, 4, 3, 16, 32), torch.randn(1, 4, 13))
    with torch.no_grad():
        a, _ = model(*x)
        b, _ = again(*x)
    assert a.pred_chunk.shape == (1, 4, 5, 13) and torch.equal(a.pred_chunk, b.pred_chunk)
    policy = MSARNNPolicy.from_checkpoint(path, device="cpu", threads=1)  # loads; acts on R̂_{t+1} as before
    assert policy.config.chunk_horizon == 5


def test_the_control_rate_is_recorded_and_an_old_checkpoint_gets_10_hz_with_a_note():
    from msarnn.checkpoint import LEGACY_CONTROL_RATE_HZ, checkpoint_control_rate

    assert checkpoint_control_rate({"control_rate_hz": 20.0}) == (20.0, None)
    rate, note = checkpoint_control_rate({"step": 3}, "runs/old/step_3")
    assert rate == LEGACY_CONTROL_RATE_HZ == 10.0
    assert "runs/old/step_3" in note and "records no control_rate_hz" in note and "assuming 10 Hz" in note
