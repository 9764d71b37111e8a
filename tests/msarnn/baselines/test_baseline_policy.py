"""The online-policy contract for every baseline: reset / step(obs) → PolicyAction with a (13,) world-frame
target, determinism by seed, temporal ensembling (ACT) and the action queue (DP)."""
import numpy as np
import pytest
import torch
from baseline_helpers import tiny_act, tiny_baseline_config, tiny_dp, write_msa_checkpoint

from msarnn.baselines import build_model
from msarnn.baselines.policy import ACTPolicy, DiffusionPolicy
from msarnn.checkpoint import save_checkpoint
from msarnn.data import MotorNormalizer
from robot_hal.interface import Observation


def _obs(seed: int, base=(0.3, -0.2, 0.1, 0.0)) -> Observation:
    rng = np.random.default_rng(seed)
    img = lambda: rng.integers(0, 255, (128, 256, 3), dtype=np.uint8)  # noqa: E731
    return Observation(left=img(), right=img(), arm_position=rng.normal(0, 0.2, 9), arm_velocity=np.zeros(9),
                       base=np.asarray(base, float), base_velocity=np.zeros(4), timestamp=0.1 * seed)


def _checkpoint(tmp_path, cfg, seed=0):
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        model = build_model(cfg)
    norm = MotorNormalizer(mean=np.zeros(13, np.float32), std=np.full(13, 0.5, np.float32), base_frame="start")
    tc = tiny_baseline_config(cfg.variant)
    return save_checkpoint(tmp_path / f"ckpt-{cfg.variant}", model, norm, step=1, train_config=tc,
                           data={"task": "take_kettle"})


POLICIES = {"act": (ACTPolicy, tiny_act), "act_ap": (ACTPolicy, lambda: tiny_act("act_ap")), "dp": (DiffusionPolicy, tiny_dp)}


@pytest.mark.parametrize("variant", sorted(POLICIES))
def test_step_contract(variant, tmp_path):
    cls, make = POLICIES[variant]
    policy = cls.from_checkpoint(_checkpoint(tmp_path, make()), threads=None)
    assert policy.task == "take_kettle" and policy.variant == variant
    policy.reset()
    for t in range(5):
        action = policy.step(_obs(t))
        assert action.target.shape == (13,) and action.target.dtype == np.float64 and np.isfinite(action.target).all()
        assert action.info["step"] == t and action.info["latency_s"] > 0
    if variant == "act_ap":
        assert action.info["points_left"].shape == (3, 2)
    with pytest.raises(ValueError, match="obs.motor has shape"):
        policy.step(Observation(left=_obs(0).left, right=_obs(0).right, arm_position=np.zeros(5),
                                arm_velocity=np.zeros(5), base=np.zeros(4), base_velocity=np.zeros(4), timestamp=0.0))


@pytest.mark.parametrize("variant", sorted(POLICIES))
def test_reset_replays_the_same_episode(variant, tmp_path):
    cls, make = POLICIES[variant]
    policy = cls.from_checkpoint(_checkpoint(tmp_path, make()), threads=None)
    runs = []
    for _ in range(2):
        policy.reset()
        runs.append(np.stack([policy.step(_obs(t)).target for t in range(6)]))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_targets_come_back_in_the_world_frame(tmp_path):
    """The base pose enters relative to the first observation; the target leaves in the world frame:
    moving the whole episode by a constant base offset moves the base targets by it."""
    policy = ACTPolicy.from_checkpoint(_checkpoint(tmp_path, tiny_act()), threads=None)
    policy.reset()
    a = policy.step(_obs(0, base=(0.0, 0.0, 0.0, 0.0))).target
    policy.reset()
    b = policy.step(_obs(0, base=(1.5, 0.0, 0.0, 0.0))).target
    np.testing.assert_allclose(b[9] - a[9], 1.5, atol=1e-9)
    np.testing.assert_allclose(b[10:], a[10:], atol=1e-9)


def test_act_ensembles_every_chunk_that_covers_the_step(tmp_path):
    policy = ACTPolicy.from_checkpoint(_checkpoint(tmp_path, tiny_act(chunk_size=3)), threads=None)
    policy.reset()
    counts = [policy.step(_obs(t)).info["ensembled"] for t in range(6)]
    assert counts == [1, 2, 3, 3, 3, 3]


def test_act_ensemble_weights_favour_the_oldest_prediction(tmp_path):
    policy = ACTPolicy.from_checkpoint(_checkpoint(tmp_path, tiny_act(chunk_size=4, temporal_ensemble_k=50.0)),
                                       threads=None)
    policy.reset()
    first = policy.step(_obs(0))
    chunk0 = policy._chunks[0][1]
    second = policy.step(_obs(1)).target     # with a huge k the oldest chunk's entry for t = 1 wins
    np.testing.assert_allclose(second, policy.motor_out(chunk0[1]), atol=1e-6)
    assert first.info["ensembled"] == 1


def test_dp_queries_every_n_action_steps_and_seeds_its_noise(tmp_path):
    ckpt = _checkpoint(tmp_path, tiny_dp(n_action_steps=2))
    policy = DiffusionPolicy.from_checkpoint(ckpt, threads=None, seed=1)
    policy.reset()
    queried = [policy.step(_obs(t)).info["queried"] for t in range(6)]
    assert queried == [True, False, True, False, True, False]
    other = DiffusionPolicy.from_checkpoint(ckpt, threads=None, seed=2)
    policy.reset()
    other.reset()
    assert not np.array_equal(policy.step(_obs(0)).target, other.step(_obs(0)).target)


def test_the_act_ap_policy_needs_its_frozen_msa_weights(tmp_path):
    """An ACT+AP checkpoint carries the MSA encoder: the points do not depend on where it came from."""
    msa = write_msa_checkpoint(tmp_path / "msa")
    from msarnn.checkpoint import load_checkpoint

    model = build_model(tiny_act("act_ap"))
    model.load_msa_encoder(load_checkpoint(msa).state_dict)
    left = torch.rand(2, 3, 16, 32)
    ref = model.attention_points(left, left)
    norm = MotorNormalizer(mean=np.zeros(13, np.float32), std=np.ones(13, np.float32), base_frame="start")
    save_checkpoint(tmp_path / "ap", model, norm, step=1, train_config=tiny_baseline_config("act_ap"))
    policy = ACTPolicy.from_checkpoint(tmp_path / "ap", threads=None)
    torch.testing.assert_close(policy.model.attention_points(left, left), ref)


@pytest.mark.parametrize("variant", sorted(POLICIES))
def test_a_baseline_carries_its_training_rate_and_a_robot_at_another_rate_is_refused(variant, tmp_path):
    from robot_hal.loop import run_episode

    cls, make = POLICIES[variant]
    cfg = make()
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0)
        model = build_model(cfg)
    norm = MotorNormalizer(mean=np.zeros(13, np.float32), std=np.full(13, 0.5, np.float32), base_frame="start")
    path = save_checkpoint(tmp_path / "ckpt", model, norm, step=1, train_config=tiny_baseline_config(cfg.variant),
                           data={"task": "take_kettle", "control_rate_hz": 15.0})
    policy = cls.from_checkpoint(path, threads=None)
    assert policy.control_rate_hz == 15.0 and policy.control_rate_note is None

    class TenHz:  # what run_episode asks of a robot before anything moves
        control_period = 0.1

    with pytest.raises(ValueError, match="trained at 15 Hz but the robot runs at 10 Hz"):
        run_episode(TenHz(), policy, 3)
