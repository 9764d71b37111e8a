import numpy as np
import pytest
import torch
from conftest import synthetic_episode, tiny_model_config

from msarnn.checkpoint import CheckpointError, save_checkpoint
from msarnn.data import MotorNormalizer, episode_to_tensors
from msarnn.model import MSARNN
from msarnn.policy import MSARNNPolicy
from robot_hal.interface import Observation
from robot_hal.loop import PolicyAction


def _obs(left, right, motor):
    return Observation(left=left, right=right, arm_position=motor[:9].astype(np.float64), arm_velocity=np.zeros(9),
                       base=motor[9:].astype(np.float64), base_velocity=np.zeros(4), timestamp=0.0)


@pytest.fixture
def ckpt(tmp_path):
    torch.manual_seed(0)
    model = MSARNN(tiny_model_config("msa")).eval()
    norm = MotorNormalizer(mean=np.linspace(-0.5, 0.5, 13).astype(np.float32), std=np.full(13, 0.2, np.float32))
    return save_checkpoint(tmp_path / "ck", model, norm, step=1), model, norm


def test_policy_steps_match_the_model_on_resized_camera_images(ckpt):
    path, model, norm = ckpt
    policy = MSARNNPolicy.from_checkpoint(path, threads=None)
    ep = synthetic_episode(3, T=4, H=64, W=128)  # camera size ≠ model size (16×32): the policy resizes
    frames = episode_to_tensors(ep.left, ep.right, 16, 32).float() / 255  # what training would see
    motor_n = torch.from_numpy(norm.normalize(ep.motor))
    with torch.no_grad():
        ref, _ = model(frames[None, :, 0], frames[None, :, 1], motor_n[None])
    policy.reset()
    for t in range(4):
        act = policy.step(_obs(ep.left[t], ep.right[t], ep.motor[t]))
        assert isinstance(act, PolicyAction)
        assert act.target.shape == (13,) and act.target.dtype == np.float64
        # The target is R̂_{t+1} de-normalized with the checkpoint's statistics; the state carries over.
        expected = norm.denormalize(ref.pred_motor[0, t].numpy())
        assert np.allclose(act.target, expected, atol=1e-5)
        for key, ref_pts in (("points_left", ref.points_left), ("points_right", ref.points_right),
                             ("pred_points_left", ref.pred_left), ("pred_points_right", ref.pred_right)):
            assert act.info[key].shape == (3, 2)
            assert np.allclose(act.info[key], ref_pts[0, t].numpy(), atol=1e-5), key
        assert 0 < act.info["latency_s"] < 5 and act.info["step"] == t


def test_reset_clears_the_recurrent_state(ckpt):
    policy = MSARNNPolicy.from_checkpoint(ckpt[0], threads=None)
    ep = synthetic_episode(4, T=3, H=16, W=32)
    obs = [_obs(ep.left[t], ep.right[t], ep.motor[t]) for t in range(3)]
    first = [policy.step(o).target for o in obs]
    policy.reset()
    again = [policy.step(o).target for o in obs]
    assert all(np.array_equal(a, b) for a, b in zip(first, again))
    assert not np.allclose(first[0], first[2])


def test_mono_policy_ignores_the_right_image(tmp_path):
    torch.manual_seed(0)
    norm = MotorNormalizer(mean=np.zeros(13, np.float32), std=np.ones(13, np.float32))
    path = save_checkpoint(tmp_path / "m", MSARNN(tiny_model_config("mono")).eval(), norm, step=1)
    policy = MSARNNPolicy.from_checkpoint(path, threads=None)
    ep = synthetic_episode(1, T=1, H=16, W=32)
    a = policy.step(_obs(ep.left[0], ep.right[0], ep.motor[0]))
    policy.reset()
    b = policy.step(_obs(ep.left[0], np.zeros_like(ep.right[0]), ep.motor[0]))
    assert np.array_equal(a.target, b.target)
    assert np.array_equal(a.info["points_left"], a.info["points_right"])
    with pytest.raises(CheckpointError, match="variant 'mono' but variant 'msa' was requested"):
        MSARNNPolicy.from_checkpoint(path, expect_variant="msa", threads=None)


def _run(policy, ep, base_shift):
    policy.reset()
    out = []
    for t in range(4):
        m = ep.motor[t].astype(np.float64).copy()
        m[9:11] += base_shift
        out.append(policy.step(_obs(ep.left[t], ep.right[t], m)).target)
    return np.array(out)


@pytest.mark.parametrize("frame", ["world", "start"])
def test_a_start_frame_policy_is_blind_to_where_the_episode_starts(tmp_path, frame):
    """base_frame "start": the model sees the base relative to the first step, so shifting every
    observed base position by (dx, dy) shifts the targets by the same (dx, dy) and changes nothing
    else; a world-frame policy sees the shift."""
    torch.manual_seed(0)
    model = MSARNN(tiny_model_config("msa")).eval()
    norm = MotorNormalizer(mean=np.zeros(13, np.float32), std=np.full(13, 0.2, np.float32), base_frame=frame)
    policy = MSARNNPolicy.from_checkpoint(save_checkpoint(tmp_path / "ck", model, norm, step=1), threads=None)
    assert policy.normalizer.base_frame == frame  # kept in the checkpoint
    ep = synthetic_episode(1, T=4, H=64, W=128)
    a, b = _run(policy, ep, np.zeros(2)), _run(policy, ep, np.array([1.0, -2.0]))
    shifted = np.allclose(b[:, 9:11] - a[:, 9:11], [1.0, -2.0], atol=1e-5) and np.allclose(np.delete(b, [9, 10], 1),
                                                                                            np.delete(a, [9, 10], 1), atol=1e-5)
    assert shifted == (frame == "start")


def test_a_velocity_policy_sees_displacements_and_drives_from_where_the_base_is(tmp_path):
    """base_repr "velocity" (kept in the checkpoint): the model's base input is the displacement since the
    last observation (zero at the first), and its predicted displacement is applied to the base pose
    observed now, so an episode whose base starts elsewhere gets the same model inputs and the same
    targets shifted by that offset; where the base stands after a step is where the next one starts."""
    torch.manual_seed(0)
    model = MSARNN(tiny_model_config("msa")).eval()
    norm = MotorNormalizer(mean=np.zeros(13, np.float32), std=np.full(13, 0.2, np.float32), base_frame="start",
                           base_repr="velocity")
    path = save_checkpoint(tmp_path / "ck", model, norm, step=1)
    policy = MSARNNPolicy.from_checkpoint(path, threads=None)
    assert (policy.normalizer.base_frame, policy.normalizer.base_repr) == ("start", "velocity")
    ep = synthetic_episode(1, T=4, H=64, W=128)
    m0 = ep.motor[0].astype(np.float64)
    seen = policy.motor_in(_obs(ep.left[0], ep.right[0], m0))[0].numpy() * 0.2
    assert np.allclose(seen[9:12], 0) and np.allclose(np.delete(seen, [9, 10, 11]), np.delete(m0, [9, 10, 11]), atol=1e-6)
    moved = m0.copy()
    moved[9] += 0.03
    seen = policy.motor_in(_obs(ep.left[1], ep.right[1], moved))[0].numpy() * 0.2
    assert np.allclose(seen[9:12], [0.03 * np.cos(m0[11]), -0.03 * np.sin(m0[11]), 0], atol=1e-6)
    target = policy.motor_out(torch.zeros(13))
    assert np.allclose(target[9:12], moved[9:12])   # a zero displacement holds the base where it is now
    policy.reset()
    a, b = _run(policy, ep, np.zeros(2)), _run(policy, ep, np.array([1.0, -2.0]))
    assert np.allclose(b[:, 9:11] - a[:, 9:11], [1.0, -2.0], atol=1e-5)
    assert np.allclose(np.delete(b, [9, 10], 1), np.delete(a, [9, 10], 1), atol=1e-5)
