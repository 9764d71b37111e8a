"""scripts/reach_gain.py: the grasp step and the base's gain to the object's place."""
import numpy as np
import pytest
from script_module import load_script


def test_the_grasp_is_the_first_step_the_fingers_are_commanded_closed():
    rg = load_script("reach_gain")
    target = np.zeros((10, 13))
    target[:, 7] = 0.03
    assert rg.grasp_step(target, 0.02) is None
    target[6:, 7] = 0.0
    target[8, 7] = 0.03  # reopening later does not move the grasp
    assert rg.grasp_step(target, 0.02) == 6


def test_a_base_that_follows_the_object_has_gain_one_and_one_that_stops_in_place_zero():
    rg = load_script("reach_gain")
    obj = np.random.default_rng(0).uniform(-0.03, 0.03, 20)
    assert rg.gain(obj, 0.5 + obj) == pytest.approx((1.0, 0.0), abs=1e-9)
    slope, res = rg.gain(obj, np.full(20, 0.5))
    assert slope == pytest.approx(0.0, abs=1e-9) and res == pytest.approx(0.0, abs=1e-9)
    slope, res = rg.gain(obj, 0.5 + 2 * obj + np.random.default_rng(1).normal(0, 0.01, 20))
    assert 1.5 < slope < 2.5 and 0.005 < res < 0.015
    assert np.isnan(rg.gain(np.zeros(5), np.ones(5))[0])  # an object that never moved says nothing
