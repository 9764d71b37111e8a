"""The "does it look" check (studies.look): a blind policy is called blind, one that reads the object is not."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from msarnn.config import ModelConfig
from msarnn.data import MotorNormalizer
from msarnn.model import MSARNN
from msarnn.policy import MSARNNPolicy
from studies.look import SwapPair, free_run, swap_check, swap_pairs, tracking, verdict


def _policy(seed: int = 0) -> MSARNNPolicy:
    torch.manual_seed(seed)
    model = MSARNN(ModelConfig(image_height=32, image_width=64, num_points=3, channels=(4, 8, 8), strides=(1, 2, 2),
                               point_hidden=8, motor_hidden=8))
    norm = MotorNormalizer(mean=np.zeros(13, np.float32), std=np.full(13, 0.1, np.float32), base_frame="start")
    return MSARNNPolicy(model, norm)


class BlindPolicy:
    """A policy that never sees the images: every frame is replaced by black before the model."""

    def __init__(self, inner):
        self.inner, self.normalizer = inner, inner.normalizer

    def reset(self):
        self.inner.reset()

    def step(self, obs):
        from dataclasses import replace

        black = np.zeros_like(obs.left)
        return self.inner.step(replace(obs, left=black, right=black))


def test_swap_pairs_are_seeded_and_put_the_object_left_and_right_of_centre():
    a, b = swap_pairs(3, seed=5), swap_pairs(3, seed=5)
    assert a == b and a != swap_pairs(3, seed=6)
    for p in a:
        assert -0.05 <= p.placement_a <= -0.02 and 0.02 <= p.placement_b <= 0.05 and abs(p.lateral) <= 0.15


def test_a_blind_policy_fails_the_swap_check_and_a_seeing_one_does_not():
    blind = swap_check(BlindPolicy(_policy()), "take_kettle", pairs=1, seed=1, max_steps=12)
    assert blind["summary"]["ratio_median"] == 0.0
    assert blind["summary"]["t0_point_shift_px_median"] == 0.0
    assert blind["summary"]["verdict"] == "blind"
    seeing = swap_check(_policy(), "take_kettle", pairs=1, seed=1, max_steps=12)
    # an untrained model is not trained to look, but its output does depend on the pixels
    assert seeing["summary"]["ratio_median"] > 0.0
    assert seeing["pairs"][0]["t0_keypoint_shift_px"] > 2.0   # the object really moved in the images


def test_the_depth_swap_moves_the_object_towards_the_robot_and_the_expert_follows():
    """axis "depth": the objects move along the robot's heading, not sideways; the expert's motion
    changes with it (its base drives further for a further object), so a policy that ignores the
    object's distance is measured as such."""
    from studies.look import _task_config, expert_motion

    pair = swap_pairs(1, seed=1)[0]
    assert _task_config(pair, 0.04, axis="depth").object_offset == (0.04, 0.0)
    assert _task_config(pair, 0.04).object_offset == (0.0, 0.04)
    with pytest.raises(ValueError, match="swap axis 'up' not in"):
        _task_config(pair, 0.04, axis="up")
    # open_microwave's expert stops the base with the handle at one place in its frame
    qa, _ = expert_motion("open_microwave", pair, pair.placement_a, 60, axis="depth")
    qb, _ = expert_motion("open_microwave", pair, pair.placement_b, 60, axis="depth")
    far = pair.placement_b - pair.placement_a
    assert (qb[-1, 9] - qa[-1, 9]) == pytest.approx(far, abs=0.02)   # the base stops further, by the offset
    assert abs(qb[-1, 10] - qa[-1, 10]) < 0.01
    blind = swap_check(BlindPolicy(_policy()), "take_kettle", pairs=1, seed=1, max_steps=12, axis="depth")
    assert blind["summary"]["ratio_median"] == 0.0 and blind["pairs"][0]["t0_keypoint_shift_px"] > 0.5


def test_free_run_feeds_the_policy_its_own_targets():
    seen = []

    class Echo:
        normalizer = None

        def reset(self):
            pass

        def step(self, obs):
            from robot_hal.loop import PolicyAction

            seen.append(obs.motor.copy())
            return PolicyAction(target=obs.motor + 1.0, info={})

    img = np.zeros((2, 8, 8, 3), np.uint8)
    targets, _, _ = free_run(Echo(), img, img, np.zeros(13))
    assert np.allclose(seen[1], targets[0]) and np.allclose(targets[1], 2.0)


def test_tracking_finds_the_point_on_the_keypoint():
    t = np.linspace(0, 1, 20)
    kp = np.stack([0.5 + 0.2 * np.sin(3 * t), 0.3 + 0.4 * t], -1)           # (T, 2) a moving keypoint
    other = np.stack([np.full(20, 0.1), np.full(20, 0.9)], -1)
    pts = np.stack([other, kp + 0.01], 1)                                     # point 1 follows it
    keypoints = np.stack([kp, kp], 1)[:, :, None]                             # (T, 2, 1, 2)
    rows = tracking([pts, pts], keypoints)
    assert [r["point"] for r in rows] == [1, 1]
    assert rows[0]["px_error"] < 4 and rows[0]["corr_col"] > 0.99


@pytest.mark.parametrize("ratio,direction,expected", [(0.0, 0.0, "blind"), (0.01, 0.9, "blind"),
                                                      (0.5, -0.5, "responds, but not towards the object"),
                                                      (0.1, 0.8, "looks weakly"), (0.9, 0.8, "looks")])
def test_verdict(ratio, direction, expected):
    assert verdict(ratio, direction) == expected
