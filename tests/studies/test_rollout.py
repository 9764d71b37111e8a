"""Closed-loop rollouts: one short episode of the shipped MSARNN in the twin, its record and trace."""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from studies.rollout import run_scenario_episode
from studies.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
CKPT = ROOT / "checkpoints" / "take_kettle" / "msa"


def _spec(task="take_kettle", horizon=6):
    return dataclasses.replace(load_scenario(ROOT / "scenarios" / task / "nominal.toml").episode(0), horizon=horizon)


def test_an_msarnn_episode_records_its_steps_and_writes_a_trace(tmp_path):
    trace = tmp_path / "t" / "ep.npz"
    rec = run_scenario_episode(_spec(), str(CKPT), "msa", trace_path=trace)
    assert rec["policy"] == "msa" and rec["horizon"] == 6 and rec["latency_ms"]["n"] == 6
    assert rec["trace"] == str(trace) and not list(trace.parent.glob("*.tmp"))
    with np.load(trace) as z:
        assert z["points_left"].shape == z["points_right"].shape == (6, 6, 2)
        assert z["h_motor"].shape == (6, 64) and np.isfinite(z["h_motor"]).all()
        assert z["motor"].shape == z["target"].shape == (6, 13) and z["stages"].shape == (6, 2)
        assert float(z["lateral_offset"]) == pytest.approx(rec["lateral_offset"])
        assert np.abs(z["h_motor"][1:] - z["h_motor"][:-1]).max() > 0  # the state evolves
        # the kettle handle's image position in both eyes at every observation the policy saw
        kp = z["keypoints_px"]
        assert kp.shape == (6, 2, 1, 2) and np.all((kp > 0) & (kp < 1))
        assert abs(kp[0, 0, 0, 1] - kp[0, 1, 0, 1]) > 0.01           # stereo disparity between the eyes


def test_the_expert_trace_has_no_model_state_and_a_checkpoint_of_another_task_is_refused(tmp_path):
    rec = run_scenario_episode(_spec(horizon=3), "expert", "expert", trace_path=tmp_path / "e.npz")
    with np.load(tmp_path / "e.npz") as z:
        assert "h_motor" not in z.files and z["motor"].shape == (3, 13)
    assert rec["video"] is None
    with pytest.raises(ValueError, match="trained on task 'take_kettle'"):
        run_scenario_episode(_spec("place_coffee", horizon=2), str(CKPT), "msa")


@pytest.mark.slow
def test_the_record_says_how_close_the_gripper_came_to_what_the_expert_acts_on():
    """closest_keypoint_m: the expert's full episode reaches the kettle handle; its first steps do not."""
    full = run_scenario_episode(_spec(horizon=150), "expert", "expert")
    start = run_scenario_episode(_spec(horizon=3), "expert", "expert")
    assert full["success"] and full["closest_keypoint_m"] < 0.03
    assert start["closest_keypoint_m"] > 0.2


@pytest.mark.parametrize("variant", ["act", "dp"])
def test_a_baseline_checkpoint_runs_in_the_same_loop(variant, tmp_path):
    """A registered policy kind (msarnn.baselines.policy_kind): the runner loads a baseline from its
    checkpoint path like MSARNN, through the same safety layer and servo."""
    import torch

    from msarnn.baselines import build_model
    from msarnn.baselines.config import ACTConfig, BaselineTrainConfig, DPConfig
    from msarnn.checkpoint import save_checkpoint
    from msarnn.data import MotorNormalizer

    small = dict(image_height=16, image_width=32, backbone_width=4)
    cfg = (DPConfig(**small, keypoints=4, feature_dim=8, horizon=4, n_action_steps=2, down_dims=(8, 16), n_groups=4,
                    step_embed_dim=8, num_train_timesteps=10, num_inference_steps=2) if variant == "dp" else
           ACTConfig(**small, d_model=16, n_heads=2, dim_feedforward=16, n_encoder_layers=1, n_vae_encoder_layers=1,
                     chunk_size=4))
    torch.manual_seed(0)
    ckpt = save_checkpoint(tmp_path / variant, build_model(cfg), MotorNormalizer(
        mean=np.zeros(13, np.float32), std=np.ones(13, np.float32), base_frame="start"), step=1,
        train_config=BaselineTrainConfig(recipe=variant, model=cfg), data={"task": "take_kettle"})
    rec = run_scenario_episode(_spec(horizon=4), str(ckpt), variant)
    assert rec["policy"] == variant and rec["latency_ms"]["n"] == 4
    with pytest.raises(ValueError, match="trained on task 'take_kettle'"):
        run_scenario_episode(_spec("place_coffee", horizon=2), str(ckpt), variant)
