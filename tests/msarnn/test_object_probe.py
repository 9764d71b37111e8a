"""The object probe of stage 2 (msarnn.object_probe): its targets, its timing, and its place in `msarnn train`."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from msarnn import checkpoint as ckpt_io
from msarnn.config import ConfigError, StageTwoConfig, apply_dict, validate
from msarnn.object_probe import MIN_EPISODES, PROBE_FILE, ObjectTargets, keypoint_features, probe_loss
from msarnn.train import train

from conftest import synthetic_episode, tiny_train_config, write_synthetic_dataset
from dataio.dataset import episode_path, write_episode


def test_features_are_the_stereo_place_and_off_image_keypoints_are_masked():
    kp = np.zeros((3, 2, 2, 2))
    kp[:, 0, :, 0], kp[:, 1, :, 0] = 0.4, 0.6       # rows left / right
    kp[:, 0, :, 1], kp[:, 1, :, 1] = 0.7, 0.5       # cols: disparity 0.2
    kp[1, 1, 1, 1] = 1.3                            # keypoint 1 off the right image at t = 1
    kp[2, 0, 0, 0] = np.nan                         # keypoint 0 unknown at t = 2
    f, v = keypoint_features(kp)
    assert f.shape == (3, 6) and v.shape == (3, 6)
    assert np.allclose(f[0], [0.5, 0.6, 0.2, 0.5, 0.6, 0.2])
    assert v[0].all() and not v[1, 3:].any() and v[1, :3].all() and not v[2, :3].any() and v[2, 3:].all()
    assert np.isfinite(f).all()


def _keypoints(T, depth, lateral):
    kp = np.zeros((T, 2, 1, 2), np.float32)
    t = np.linspace(0, 1, T)
    kp[:, :, 0, 0] = 0.3 + 0.4 * t[:, None]                          # the approach every episode shares
    kp[:, 0, 0, 1] = 0.5 + lateral + depth / 2 + 0.1 * t
    kp[:, 1, 0, 1] = 0.5 + lateral - depth / 2 + 0.1 * t
    return kp


def test_targets_remove_the_shared_approach_and_scale_each_feature_per_step():
    rng = np.random.default_rng(0)
    depths, laterals = rng.uniform(0.01, 0.03, 8), rng.uniform(-0.2, 0.2, 8)
    kps = [_keypoints(10 if i >= 8 - (MIN_EPISODES - 1) else 6, d, l) for i, (d, l) in enumerate(zip(depths, laterals))]
    targets = ObjectTargets.fit(kps, list(range(8)))
    ys, ms = zip(*(targets.episode(k) for k in kps))
    y = np.stack([y[:6] for y in ys])                 # (8, 6, 3) the steps all episodes reach
    assert np.allclose(y.mean(0), 0, atol=1e-5) and np.allclose(y.std(0)[:, 1:], 1, atol=1e-4)
    assert np.allclose(y[:, 0, 0], 0)                 # the row is the clock's alone: nothing to predict
    # the disparity target orders the episodes by their depth, whatever their lateral place
    assert np.array_equal(np.argsort(y[:, 3, 2]), np.argsort(depths))
    assert ms[7][:6].all() and not ms[7][6:].any()   # steps fewer than MIN_EPISODES episodes reach: no target
    with pytest.raises(ValueError, match="keypoints_px"):
        ObjectTargets.fit(None, [0])


def test_probe_loss_compares_the_prediction_at_t_plus_1_with_the_target_at_t():
    y = torch.randn(2, 5, 3)
    m = torch.ones(2, 5, 3, dtype=torch.bool)
    shifted = torch.cat([torch.zeros(2, 1, 3), y[:, :-1]], 1)
    assert probe_loss(shifted, y, m).item() == pytest.approx(0.0, abs=1e-12)
    assert probe_loss(y, y, m).item() > 0.1
    m[:, :-1] = False                                 # nothing valid but the last target, which has no prediction
    assert probe_loss(y, y, m).item() == 0.0


def _data_with_keypoints(folder, n=6, T=12):
    for i in range(n):
        ep = synthetic_episode(100 + i, T)
        ep.keypoints_px = _keypoints(T, 0.01 + 0.004 * i, 0.05 * (i - n / 2))
        write_episode(episode_path(folder, i), ep)
    return folder


def staged(object_weight):
    cfg = tiny_train_config(steps=4)
    return replace(cfg, stage2=StageTwoConfig(steps=6, batch_size=2, copies=1, checkpoint_every=3, val_every=3,
                                              warmup_steps=2, object_weight=object_weight))


class Stop(Exception):
    pass


def test_stage2_trains_the_probe_beside_the_hlstm_and_resumes_it_exactly(tmp_path):
    data = _data_with_keypoints(tmp_path / "data")
    plain = train(staged(0.0), data, tmp_path / "plain", quiet=True, log=lambda m: None)
    lines: list[str] = []
    probed = train(staged(1.0), data, tmp_path / "probed", quiet=True, log=lines.append)
    assert not (plain.checkpoint / PROBE_FILE).exists() and (probed.checkpoint / PROBE_FILE).is_file()
    assert "object" in probed.train_metrics and "object" in probed.val_metrics
    assert any("L_o" in line for line in lines) and any("val @" in line and "L_o" in line for line in lines)
    assert "object" in (tmp_path / "probed" / "losses.csv").read_text().splitlines()[0].split(",")
    a, b = ckpt_io.load_checkpoint(plain.checkpoint).state_dict, ckpt_io.load_checkpoint(probed.checkpoint).state_dict
    assert set(a) == set(b)                           # the model is the same model: the probe is not in it
    assert all(torch.equal(a[k], b[k]) for k in a if k.startswith("encoder."))
    assert any(not torch.equal(a[k], b[k]) for k in a if k.startswith("hlstm.lstm_"))  # its gradient reaches the core

    def stop_at(done, metrics):
        if done == 8:  # after stage 2's checkpoint at step 7
            raise Stop

    with pytest.raises(Stop):
        train(staged(1.0), data, tmp_path / "cut", quiet=True, log=lambda m: None, on_step=stop_at)
    resumed = train(staged(1.0), data, tmp_path / "cut", quiet=True, log=lambda m: None)
    assert resumed.resumed_from == 7
    c = ckpt_io.load_checkpoint(resumed.checkpoint).state_dict
    assert all(torch.equal(b[k], c[k]) for k in b)
    pa, pc = load_file(str(probed.checkpoint / PROBE_FILE)), load_file(str(resumed.checkpoint / PROBE_FILE))
    assert all(torch.equal(pa[k], pc[k]) for k in pa)
    # a stage-2 checkpoint that lost its probe cannot resume the probed run: said, not a fresh probe
    with pytest.raises(Stop):
        train(staged(1.0), data, tmp_path / "lost", quiet=True, log=lambda m: None, on_step=stop_at)
    (ckpt_io.step_dir(tmp_path / "lost", 7) / PROBE_FILE).unlink()
    with pytest.raises(ckpt_io.CheckpointError, match=f"no {PROBE_FILE}"):
        train(staged(1.0), data, tmp_path / "lost", quiet=True, log=lambda m: None)


def test_object_weight_is_validated_and_needs_keypoints(tmp_path):
    for bad in (-1, 101):
        with pytest.raises(ConfigError, match=r"object_weight must be in \[0, 100\]"):
            validate(apply_dict(tiny_train_config(), {"stage2": {"object_weight": bad}}))
    with pytest.raises(ConfigError, match=r"\[stage2\].object_weight: expected a finite number"):
        validate(apply_dict(tiny_train_config(), {"stage2": {"object_weight": float("nan")}}))
    data = write_synthetic_dataset(tmp_path / "plain", n=4)
    with pytest.raises(ConfigError, match="object_weight = 1.0 needs keypoints_px"):
        train(staged(1.0), data, tmp_path / "run", quiet=True, log=lambda m: None)
