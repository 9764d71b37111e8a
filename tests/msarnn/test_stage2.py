"""Staged training: the fast HLSTM sequence forward, stage 2 inside `msarnn train`, --stage1, resume."""
from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import torch

from msarnn import checkpoint as ckpt_io
from msarnn.config import ConfigError, StageTwoConfig, apply_dict, validate
from msarnn.hlstm import HierarchicalLSTM
from msarnn.staged_run import seed_config_from_stage1
from msarnn.train import train

from conftest import offset_commands, tiny_train_config, write_synthetic_dataset


@pytest.mark.parametrize("point_hidden,motor_hidden", [(16, 16), (12, 20)])
def test_sequence_equals_the_step_loop_in_outputs_and_gradients(point_hidden, motor_hidden):
    torch.manual_seed(0)
    ref = HierarchicalLSTM(5, 13, point_hidden, motor_hidden).double()
    fast = HierarchicalLSTM(5, 13, point_hidden, motor_hidden).double()
    fast.load_state_dict(ref.state_dict())
    b, t = 3, 17
    pl, pr, m = torch.rand(b, t, 5, 2).double(), torch.rand(b, t, 5, 2).double(), torch.randn(b, t, 13).double()
    state = type(ref.initial_state(b))(*[torch.randn_like(x).double() for x in ref.initial_state(b)])
    outs, s = [], state
    for i in range(t):
        ol, orr, oj, s = ref.step(pl[:, i], pr[:, i], m[:, i], s)
        outs.append((ol, orr, oj, s.h_motor))
    ref_l, ref_r, ref_j, ref_h = (torch.stack(v, 1) for v in zip(*outs))
    seq = fast.sequence(pl, pr, m, state)
    for a, b_ in ((seq.pred_left, ref_l), (seq.pred_right, ref_r), (seq.pred_motor, ref_j), (seq.h_motor, ref_h)):
        assert torch.allclose(a, b_, atol=1e-12)
    for a, b_ in zip(seq.state, s):
        assert torch.allclose(a, b_, atol=1e-12)
    w = torch.randn_like(ref_j)
    ((ref_j * w).sum() + ref_l.square().sum() + ref_r.sum() + s.h_high.sum()).backward()
    ((seq.pred_motor * w).sum() + seq.pred_left.square().sum() + seq.pred_right.sum() + seq.state.h_high.sum()).backward()
    for (name, p_ref), p_fast in zip(ref.named_parameters(), fast.parameters()):
        assert torch.allclose(p_ref.grad, p_fast.grad, rtol=1e-9, atol=1e-12), name


def staged_config(stage1_steps=4, stage2_steps=6):
    cfg = tiny_train_config(steps=stage1_steps)
    return replace(cfg, stage2=StageTwoConfig(steps=stage2_steps, batch_size=2, copies=2, checkpoint_every=3,
                                              val_every=3, warmup_steps=2))


def weights(path):
    return ckpt_io.load_checkpoint(path).state_dict


@pytest.fixture
def data(tmp_path):
    return write_synthetic_dataset(tmp_path / "data", n=6)


def test_stage2_trains_only_the_recurrent_core_and_records_each_stage(data, tmp_path):
    run = tmp_path / "run"
    result = train(staged_config(), data, run, quiet=True, log=lambda m: None)
    assert result.steps == 10 and result.checkpoint.name == "step_00000010"
    s1, s2 = weights(ckpt_io.step_dir(run, 4)), weights(result.checkpoint)
    enc = [k for k in s1 if k.startswith("encoder.")]
    assert enc and all(torch.equal(s1[k], s2[k]) for k in enc)          # frozen: bit-identical, BN stats too
    assert any(not torch.equal(s1[k], s2[k]) for k in s1 if k.startswith("hlstm."))
    stages = json.loads((run / "stages.json").read_text())
    assert stages["stage1"]["updates"] == 4 and stages["stage2"]["updates"] == 6
    assert stages["stage2"]["val"]["motor"] > 0 and stages["stage2"]["sec_per_update"] > 0
    meta = ckpt_io.load_checkpoint(result.checkpoint).meta
    assert meta["metrics"]["stage"] == 2 and meta["train_config"]["stage2"]["steps"] == 6
    # stage 1's last checkpoint survives pruning (keep_checkpoints = 2)
    names = sorted(p.name for p in (run / "checkpoints").iterdir())
    assert "step_00000004" in names and names[-1] == "step_00000010"


class Stop(Exception):
    pass


def test_a_run_killed_in_stage2_resumes_to_the_uninterrupted_result(data, tmp_path):
    whole = train(staged_config(), data, tmp_path / "whole", quiet=True, log=lambda m: None)

    def stop_at(done, metrics):
        if done == 8:  # after stage 2's checkpoint at step 7
            raise Stop

    with pytest.raises(Stop):
        train(staged_config(), data, tmp_path / "cut", quiet=True, log=lambda m: None, on_step=stop_at)
    resumed = train(staged_config(), data, tmp_path / "cut", quiet=True, log=lambda m: None)
    assert resumed.resumed_from == 7
    a, b = weights(whole.checkpoint), weights(resumed.checkpoint)
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_stage1_checkpoint_starts_a_run_at_stage2(data, tmp_path):
    first = train(replace(staged_config(), stage2=StageTwoConfig()), data, tmp_path / "s1", quiet=True, log=lambda m: None)
    cfg = seed_config_from_stage1(staged_config(stage1_steps=999), first.checkpoint)
    assert cfg.optim.steps == 4 and cfg.stage2.steps == 6           # stage 1's config, the asked stage 2
    result = train(cfg, data, tmp_path / "s2", quiet=True, log=lambda m: None, stage1=first.checkpoint)
    assert result.steps == 10 and result.resumed_from == 4
    stages = json.loads((tmp_path / "s2" / "stages.json").read_text())
    assert stages["stage1"]["from_checkpoint"] == str(first.checkpoint)
    # the same as running both stages in one go
    whole = train(staged_config(), data, tmp_path / "whole", quiet=True, log=lambda m: None)
    a, b = weights(whole.checkpoint), weights(result.checkpoint)
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_stage1_refuses_other_data_and_unfinished_checkpoints(data, tmp_path):
    keep_all = staged_config()
    keep_all = replace(keep_all, stage2=StageTwoConfig(), run=replace(keep_all.run, keep_checkpoints=5))
    first = train(keep_all, data, tmp_path / "s1", quiet=True, log=lambda m: None)
    other = write_synthetic_dataset(tmp_path / "other", n=8)
    cfg = seed_config_from_stage1(staged_config(), first.checkpoint)
    with pytest.raises(ckpt_io.CheckpointError, match="trained on other episodes"):
        train(cfg, other, tmp_path / "x", quiet=True, log=lambda m: None, stage1=first.checkpoint)
    same_names = write_synthetic_dataset(tmp_path / "same-names", n=6, T=14)   # other demonstrations, same names
    with pytest.raises(ckpt_io.CheckpointError, match="other demonstrations under the same names"):
        train(cfg, same_names, tmp_path / "w", quiet=True, log=lambda m: None, stage1=first.checkpoint)
    early = ckpt_io.step_dir(tmp_path / "s1", 2)
    with pytest.raises(ckpt_io.CheckpointError, match="not a finished stage 1"):
        train(cfg, data, tmp_path / "y", quiet=True, log=lambda m: None, stage1=early)
    with pytest.raises(ConfigError, match=r"--stage1 needs \[stage2\] steps"):
        train(replace(cfg, stage2=StageTwoConfig()), data, tmp_path / "z", quiet=True, log=lambda m: None,
              stage1=first.checkpoint)


def test_stage2_config_is_validated():
    with pytest.raises(ConfigError, match=r"\[stage2\] steps must be ≥ 0"):
        validate(apply_dict(tiny_train_config(), {"stage2": {"steps": -1}}))
    with pytest.raises(ConfigError, match="batch_sizes"):
        apply_dict(tiny_train_config(), {"stage2": {"batch_sizes": 4}})


def test_stage1_other_data_continues_a_checkpoint_of_the_same_task_on_other_demonstrations(data, tmp_path):
    first = train(replace(staged_config(), stage2=StageTwoConfig()), data, tmp_path / "s1", quiet=True, log=lambda m: None)
    cfg = seed_config_from_stage1(staged_config(), first.checkpoint)
    other = write_synthetic_dataset(tmp_path / "other", n=6, T=14)
    lines = []
    result = train(cfg, other, tmp_path / "s2", quiet=True, log=lines.append, stage1=first.checkpoint,
                   stage1_other_data=True)
    assert result.steps == 10 and any("trained on other demonstrations" in m for m in lines)
    stages = json.loads((tmp_path / "s2" / "stages.json").read_text())
    assert stages["stage1"]["other_data"] is True and stages["stage1"]["trained_on"] == str(data)
    meta = ckpt_io.load_checkpoint(result.checkpoint).meta
    assert meta["data"]["dir"] == str(other)
    assert meta["normalization"]["mean"] == ckpt_io.load_checkpoint(first.checkpoint).meta["normalization"]["mean"]


def test_stage2_can_learn_the_base_as_a_velocity_on_a_pose_trained_stage1(data, tmp_path):
    """--stage1 with data.base_repr "velocity": the base x, y, yaw statistics are refitted on the velocity
    view of the training episodes, every other DoF keeps stage 1's; the run's checkpoints say velocity,
    so the online policy drives by displacements; a run trained as a velocity from the start does too."""
    from msarnn.data import MotorNormalizer, load_episodes, model_motors, split_indices
    from msarnn.policy import MSARNNPolicy

    first = train(replace(staged_config(), stage2=StageTwoConfig()), data, tmp_path / "s1", quiet=True, log=lambda m: None)
    pose_norm = ckpt_io.load_checkpoint(first.checkpoint).normalizer
    asked = staged_config(stage1_steps=999)
    cfg = seed_config_from_stage1(replace(asked, data=replace(asked.data, base_repr="velocity")), first.checkpoint)
    assert cfg.data.base_repr == "velocity"
    lines = []
    result = train(cfg, data, tmp_path / "s2", quiet=True, log=lines.append, stage1=first.checkpoint)
    assert any("stage 2 trains it as a velocity" in line for line in lines)
    norm = ckpt_io.load_checkpoint(result.checkpoint).normalizer
    assert (pose_norm.base_repr, norm.base_repr) == ("pose", "velocity")
    keep = [i for i in range(13) if i not in (9, 10, 11)]
    assert np.array_equal(norm.mean[keep], pose_norm.mean[keep]) and np.array_equal(norm.std[keep], pose_norm.std[keep])
    eps = load_episodes(data, cfg.model.image_height, cfg.model.image_width)
    train_idx, _ = split_indices(len(eps), cfg.data.val_fraction, cfg.run.seed)
    refit = MotorNormalizer.fit(model_motors([eps.motor[i] for i in train_idx], "start", "velocity"))
    assert np.allclose(norm.mean[9:12], refit.mean[9:12]) and not np.allclose(norm.mean[9:12], pose_norm.mean[9:12])
    assert json.loads((tmp_path / "s2" / "stages.json").read_text())["stage1"]["base_repr"] == "pose"
    assert MSARNNPolicy.from_checkpoint(result.checkpoint, threads=None).normalizer.base_repr == "velocity"
    # resuming that run keeps the velocity (the checkpoint's normalizer and the saved config agree)
    again = train(cfg, data, tmp_path / "s2", quiet=True, log=lambda m: None)
    assert again.steps == result.steps
    whole_cfg = replace(staged_config(), data=replace(staged_config().data, base_repr="velocity"))
    whole = train(whole_cfg, data, tmp_path / "v", quiet=True, log=lambda m: None)
    assert ckpt_io.load_checkpoint(whole.checkpoint).normalizer.base_repr == "velocity"


def test_a_synthesised_longer_approach_drives_the_extra_distance_first_in_both_base_views():
    from msarnn.approach import approach_frames, extended_approach
    from robot_hal.odometry import BaseCodec

    world = np.zeros((40, 13))
    world[:, 0] = np.linspace(0, 1, 40)                              # the arm moves
    world[5:25, 9] = np.linspace(-0.5, 0.0, 20)                      # the base drives 0.5 m, then stops
    world[:5, 9], world[25:, 9] = -0.5, 0.0
    for rep in ("pose", "velocity"):
        seen = BaseCodec("start", rep).encode_sequence(world)
        motor, n = extended_approach(seen, rep, 0.3)
        assert n == int(np.ceil(0.3 / (0.5 / 19))) and motor.shape == (40 + n, 13)
        x = motor[:, 9] if rep == "pose" else np.cumsum(motor[:, 9])
        assert x[0] == pytest.approx(0) and x[n] == pytest.approx(0.3, abs=1e-6) and x[-1] == pytest.approx(0.8, abs=1e-5)
        assert np.all(np.diff(x[:n + 1]) > 0)                          # the prefix drives forward at one speed
        assert np.all(motor[:n, 0] == seen[0, 0]) and np.allclose(motor[n:, 0], seen[:, 0])   # the arm waits
    assert extended_approach(np.zeros((10, 13), np.float32), "pose", 0.3) is None
    frames = approach_frames(torch.rand(2, 3, 16, 32), 4, 0.3, 1.1)
    assert frames.shape == (4, 2, 3, 16, 32)


def test_a_synthesised_approach_is_commanded_where_it_drives_then_as_the_demonstration():
    """extended_targets: the command targets of an extended approach — in the prefix the base commanded to the
    state it then reaches and the arm to the demonstrator's first (held) command; then the demonstration's own
    commands, their poses moved ahead by the extra distance (pose view) or unchanged (a velocity is relative)."""
    from msarnn.data import command_targets
    from msarnn.approach import extended_approach, extended_targets
    from robot_hal.odometry import BaseCodec

    world = np.zeros((30, 13))
    world[:, 0] = np.linspace(0, 1, 30)
    world[3:20, 9] = np.linspace(-0.4, 0.0, 17)
    world[:3, 9], world[20:, 9] = -0.4, 0.0
    commands = world.copy()
    commands[:-1] = world[1:]
    commands[:, 7] = -0.01                                            # the gripper squeezed past what it reaches
    for rep in ("pose", "velocity"):
        codec = BaseCodec("start", rep)
        seen = codec.encode_sequence(world)
        targets = codec.encode_targets(seen, command_targets(seen, BaseCodec("start", "pose").encode_sequence(commands)))
        motor, n = extended_approach(seen, rep, 0.2)
        ext = extended_targets(targets, motor, n, rep, 0.2)
        assert ext.shape == motor.shape
        assert np.allclose(ext[:n + 1, 9:12], motor[:n + 1, 9:12])         # the drive: commanded where it goes
        assert np.allclose(ext[1:n + 1, 7], -0.01) and np.allclose(ext[1:n + 1, 0], targets[1, 0])   # held
        shift = 0.2 if rep == "pose" else 0.0
        assert np.allclose(ext[n + 1:, 9], targets[1:, 9] + shift, atol=1e-6)
        assert np.allclose(ext[n + 1:, :9], targets[1:, :9])
    with pytest.raises(ValueError, match="at least 2 steps"):
        extended_targets(np.zeros((1, 13)), np.zeros((3, 13)), 2, "pose", 0.1)


def test_stage2_trains_on_synthesised_approaches_towards_the_commands(data, tmp_path):
    offset_commands(data, -0.2, 4)
    cfg = replace(staged_config(), stage2=replace(staged_config().stage2, approach_copies=1, approach_extend=0.3))
    cfg = replace(cfg, data=replace(cfg.data, target="command", base_frame="start", base_repr="velocity",
                                    zoom_focus=(-0.3, 0.5)))
    said = []
    result = train(cfg, data, tmp_path / "run", quiet=True, log=said.append)
    assert ckpt_io.load_checkpoint(result.checkpoint).meta["train_config"]["data"]["zoom_focus"] == [-0.3, 0.5]
    assert any("holds no self_mask.npz" in m for m in said)               # said, since the arm then shrinks too
    from dataio.dataset import write_self_mask

    write_self_mask(data, np.zeros((2, 16, 32), bool))
    said.clear()
    train(cfg, data, tmp_path / "masked", quiet=True, log=said.append)
    assert not any("self_mask" in m for m in said)


def test_a_synthesised_approach_leaves_the_robots_own_body_in_place():
    """approach_frames with a self mask: the scene shrinks, the robot's body (which drives with its cameras)
    stays exactly where the first frame shows it, and no shrunk copy of the body appears elsewhere."""
    from msarnn.approach import approach_frames, fill_rows

    first = torch.full((2, 3, 16, 32), 0.6)
    first[:, :, 2:5, 12:20] = 0.9                                    # the object, far up the frame
    first[:, :, 10:16, 24:30] = 0.05                                 # the dark arm at the bottom
    mask = torch.zeros(2, 1, 16, 32)
    mask[:, :, 10:16, 24:30] = 1.0
    plain = approach_frames(first, 3, 0.5, 1.0, (-0.3, 0.5))
    kept = approach_frames(first, 3, 0.5, 1.0, (-0.3, 0.5), mask)
    arm = mask[0, 0].bool()
    assert torch.equal(kept[:, :, :, arm], first[None].expand(3, -1, -1, -1, -1)[:, :, :, arm])
    assert (plain[0, 0, 0][arm] > 0.3).any()                          # without it the arm shrank away
    assert (plain[0, 0, 0][~arm] < 0.3).any() and not (kept[0, 0, 0][~arm] < 0.3).any()   # and left a copy
    assert not torch.equal(kept[0], first)                            # the scene still zoomed
    filled = fill_rows(first, mask)
    assert torch.allclose(filled[:, :, 12, 24:30], torch.tensor(0.6))  # the arm's rows: the rest's colour


def test_stage2_trains_on_synthesised_approaches_deterministically(data, tmp_path):
    cfg = replace(staged_config(), stage2=replace(staged_config().stage2, approach_copies=1, approach_extend=0.3))
    assert_deterministic_and_not_plain(cfg, data, tmp_path)


def assert_deterministic_and_not_plain(cfg, data, tmp_path):
    """Two runs of `cfg` give bit-identical weights; the plain staged config gives other recurrent weights."""
    a = train(cfg, data, tmp_path / "a", quiet=True, log=lambda m: None)
    b = train(cfg, data, tmp_path / "b", quiet=True, log=lambda m: None)
    wa, wb = weights(a.checkpoint), weights(b.checkpoint)
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    plain = weights(train(staged_config(), data, tmp_path / "p", quiet=True, log=lambda m: None).checkpoint)
    assert any(not torch.equal(wa[k], plain[k]) for k in wa if k.startswith("hlstm."))


def test_point_input_lr_moves_only_the_point_lstms_input_weights_faster(data, tmp_path):
    """[stage2] point_input_lr = s: the point LSTMs' W_ih take steps s times as large (Adam's first steps are
    ~lr per weight), every other recurrent weight the same steps as without it; a killed and resumed run
    with it equals the uninterrupted one (the multiplier lives in the saved parameter groups)."""
    def run(s, name, **kw):
        cfg = replace(staged_config(), stage2=replace(staged_config().stage2, point_input_lr=s))
        return train(cfg, data, tmp_path / name, quiet=True, log=lambda m: None, **kw)

    one, ten = run(1.0, "one"), run(10.0, "ten")
    s1 = weights(ckpt_io.step_dir(tmp_path / "one", 4))
    d1, d10 = weights(one.checkpoint), weights(ten.checkpoint)
    step = lambda w, k: (w[k] - s1[k]).abs().max().item()  # noqa: E731
    for k in ("hlstm.lstm_left.weight_ih", "hlstm.lstm_right.weight_ih"):
        assert step(d10, k) > 4 * step(d1, k)
    for k in ("hlstm.lstm_motor.weight_ih", "hlstm.lstm_high.weight_hh", "hlstm.head_motor.weight"):
        assert step(d10, k) < 2 * step(d1, k)

    def stop_at(done, metrics):
        if done == 8:
            raise Stop

    with pytest.raises(Stop):
        run(10.0, "cut", on_step=stop_at)
    resumed = run(10.0, "cut")
    assert resumed.resumed_from == 7
    a, b = weights(ten.checkpoint), weights(resumed.checkpoint)
    assert all(torch.equal(a[k], b[k]) for k in a)
    with pytest.raises(ConfigError, match=r"point_input_lr must be in \(0, 100\]"):
        validate(apply_dict(tiny_train_config(), {"stage2": {"point_input_lr": 0}}))


def test_point_noise_perturbs_the_point_inputs_only_and_is_a_function_of_the_seed(data, tmp_path):
    """[stage2] point_noise = σ: the batch's point inputs are its cached points plus per-step Gaussian noise of
    std σ (L_p's targets stay the clean points); the same seed gives the same weights, and they differ from a
    run without it."""
    from msarnn.data import MotorNormalizer, load_episodes
    from msarnn.stage2 import PointCache, PointSampler

    cfg = replace(staged_config(), stage2=replace(staged_config().stage2, point_noise=0.01))
    eps = load_episodes(data, cfg.model.image_height, cfg.model.image_width)
    torch.manual_seed(0)
    cache = PointCache({e: [torch.rand(eps.motor[e].shape[0], 2, 3, 2)] for e in range(len(eps))})
    norm = MotorNormalizer.fit([eps.motor[e] for e in range(len(eps))], base_frame=cfg.data.base_frame)
    batch = PointSampler(cache, list(range(len(eps))), norm, eps, cfg).batch(0)
    diff = (batch.points_in - batch.points)[batch.mask]
    assert 0.008 < float(diff.std()) < 0.012 and abs(float(diff.mean())) < 0.002
    plain = PointSampler(cache, list(range(len(eps))), norm, eps, staged_config()).batch(0)
    assert plain.points_in is None and torch.equal(plain.points, batch.points)
    assert_deterministic_and_not_plain(cfg, data, tmp_path)
    with pytest.raises(ConfigError, match=r"point_noise must be in \[0, 0.1\]"):
        validate(apply_dict(tiny_train_config(), {"stage2": {"point_noise": -0.01}}))


def test_free_running_sequences_read_their_own_previous_prediction(data, tmp_path):
    """[stage2] free_run: a free sequence's motor input after step 0 is its own previous prediction (detached)
    plus the batch's input noise for that step; a teacher-forced one computes what `sequence` computes; the
    share is drawn per sequence from the batch's seed; training with it is deterministic and differs."""
    from msarnn.hlstm import HierarchicalLSTM
    from msarnn.stage2 import free_running

    torch.manual_seed(0)
    hl = HierarchicalLSTM(3, 13, 8, 8)
    b, t = 3, 9
    pts = torch.rand(b, t, 3, 2)
    motor = torch.randn(b, t, 13)
    motor_in = motor + 0.1 * torch.randn(b, t, 13)
    free = torch.tensor([True, False, True])
    out = free_running(hl, pts, pts, motor_in, free, motor_in - motor)
    ref = hl.sequence(pts, pts, motor_in)
    assert torch.allclose(out.pred_motor[1], ref.pred_motor[1], atol=1e-6)     # teacher-forced row
    assert not torch.allclose(out.pred_motor[0], ref.pred_motor[0], atol=1e-3)
    state, prev = hl.initial_state(1), None                                    # free row 2, by hand
    for i in range(t):
        m_in = motor_in[2:3, i] if prev is None else prev + (motor_in - motor)[2:3, i]
        _, _, prev, state = hl.step(pts[2:3, i], pts[2:3, i], m_in, state)
        assert torch.allclose(out.pred_motor[2, i], prev[0], atol=1e-6)
    out.pred_motor.sum().backward()                                            # the feedback is detached:
    assert hl.head_motor.weight.grad is not None                               # gradients flow per step only
    cfg = replace(staged_config(), stage2=replace(staged_config().stage2, free_run=0.5))
    assert_deterministic_and_not_plain(cfg, data, tmp_path)

    def stop_at(done, metrics):
        if done == 8:
            raise Stop

    with pytest.raises(Stop):                                                  # killed mid stage 2, resumed
        train(cfg, data, tmp_path / "cut", quiet=True, log=lambda m: None, on_step=stop_at)
    resumed = train(cfg, data, tmp_path / "cut", quiet=True, log=lambda m: None)
    a, b_ = weights(tmp_path / "a" / "checkpoints" / resumed.checkpoint.name), weights(resumed.checkpoint)
    assert resumed.resumed_from == 7 and all(torch.equal(a[k], b_[k]) for k in a)
    with pytest.raises(ConfigError, match=r"free_run must be in \[0, 1\]"):
        validate(apply_dict(tiny_train_config(), {"stage2": {"free_run": 1.5}}))


def test_stage2_with_command_targets_feeds_the_states_and_trains_towards_the_commands(data, tmp_path):
    """[data] target = "command" in stage 2: the batches' targets are the commands sent a step earlier, the motor
    inputs the states (the noise of a state-target batch of the same seed added to them); a whole staged run
    trains and records the setting."""
    from msarnn.data import MotorNormalizer, load_episodes, use_command_targets
    from msarnn.stage2 import PointCache, PointSampler

    offset_commands(data, -0.2, 4)
    cfg = staged_config()
    cfg = replace(cfg, data=replace(cfg.data, target="command", motor_noise=0.1))
    plain = load_episodes(data, cfg.model.image_height, cfg.model.image_width)
    eps = load_episodes(data, cfg.model.image_height, cfg.model.image_width)
    use_command_targets(eps, "world", "pose", data)
    torch.manual_seed(0)
    cache = PointCache({e: [torch.rand(eps.motor[e].shape[0], 2, 3, 2)] for e in range(len(eps))})
    norm = MotorNormalizer.fit(plain.motor)
    idx = list(range(len(eps)))
    a = PointSampler(cache, idx, norm, eps, cfg).batch(2)
    b = PointSampler(cache, idx, norm, plain, replace(cfg, data=replace(cfg.data, target="state"))).batch(2)
    assert torch.allclose(a.motor_in, b.motor_in)
    shift = ((a.motor - b.motor)[:, 1:, 4] - (b.motor[:, :-1, 4] - b.motor[:, 1:, 4])) * float(norm.std[4])
    assert torch.allclose(shift[a.mask[:, 1:]], torch.tensor(-0.2), atol=1e-4)
    assert torch.allclose(a.motor_in - a.states, b.motor_in - b.motor)   # free running adds the same noise
    result = train(cfg, data, tmp_path / "run", quiet=True, log=lambda m: None)
    assert ckpt_io.load_checkpoint(result.checkpoint).meta["train_config"]["data"]["target"] == "command"
    free = replace(cfg, stage2=replace(cfg.stage2, free_run=1.0))                 # its command fed back
    assert train(free, data, tmp_path / "free", quiet=True, log=lambda m: None).steps == result.steps


def test_the_cli_refuses_another_seed_with_stage1_and_says_which_data_settings_stage1_keeps(data, tmp_path, capsys):
    """`msarnn train --stage1 CKPT` continues that run: a --seed other than its own would be silently dropped
    (the split and every draw are stage 1's), so it is refused; [data] settings --config asks for that differ
    from stage 1's are named in the log (stage 1's are used)."""
    from msarnn.cli import main
    from msarnn.config_io import save_config_toml

    cfg = staged_config()
    first = train(replace(cfg, stage2=StageTwoConfig()), data, tmp_path / "s1", quiet=True, log=lambda m: None)
    conf = tmp_path / "c.toml"
    save_config_toml(replace(cfg, data=replace(cfg.data, zoom_focus=(-0.3, 0.5))), conf)
    base = ["train", "--data", str(data), "--config", str(conf), "--stage1", str(first.checkpoint)]
    assert main(base + ["--out", str(tmp_path / "r4"), "--seed", "4"]) != 0
    assert "--seed 4 with --stage1" in capsys.readouterr().err and not (tmp_path / "r4").exists()
    assert main(base + ["--out", str(tmp_path / "r3"), "--seed", "3"]) == 0
    assert "[data] as stage 1 trained, not as --config says: zoom_focus = () (asked (-0.3, 0.5))" in capsys.readouterr().out
