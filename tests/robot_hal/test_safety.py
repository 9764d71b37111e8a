"""robot_hal.safety: refusal of non-finite targets, joint-range and step clipping, reasons."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from fake_robot import TEST_HOME, make_test_spec  # noqa: E402

from robot_hal.safety import SafetyLimits, apply_safety, limits_from_spec  # noqa: E402

SPEC = make_test_spec()
LIMITS = limits_from_spec(SPEC, 0.1)


def test_limits_from_spec_scales_velocity_by_period():
    lim = limits_from_spec(SPEC, 0.05)
    np.testing.assert_allclose(lim.max_step, SPEC.max_velocity * 0.05)
    np.testing.assert_array_equal(lim.lower, SPEC.lower)
    np.testing.assert_array_equal(lim.upper, SPEC.upper)
    assert lim.names == SPEC.names
    with pytest.raises(ValueError, match="control_period"):
        limits_from_spec(SPEC, 0.0)


def test_limits_are_read_only_and_validated():
    with pytest.raises(ValueError):
        LIMITS.lower[0] = 1.0
    with pytest.raises(ValueError, match="lower > upper at DoF \\[1\\]"):
        SafetyLimits(lower=np.array([0.0, 1.0]), upper=np.array([1.0, 0.5]), max_step=np.ones(2))
    with pytest.raises(ValueError, match="max_step must be > 0"):
        SafetyLimits(lower=np.zeros(2), upper=np.ones(2), max_step=np.array([1.0, 0.0]))
    with pytest.raises(ValueError, match="names"):
        SafetyLimits(lower=np.zeros(2), upper=np.ones(2), max_step=np.ones(2), names=("a",))


def test_none_holds_previous_as_a_copy():
    prev = TEST_HOME.copy()
    res = apply_safety(None, prev, LIMITS)
    assert res.requested is None and not res.refused and not res.clipped.any() and res.reasons == []
    np.testing.assert_array_equal(res.applied, prev)
    res.applied[0] = 99.0
    assert prev[0] == TEST_HOME[0]


def test_in_range_small_step_passes_unchanged():
    target = TEST_HOME + 0.3 * LIMITS.max_step
    res = apply_safety(target, TEST_HOME, LIMITS)
    assert not res.refused and not res.clipped.any() and res.reasons == []
    np.testing.assert_array_equal(res.applied, target)
    np.testing.assert_array_equal(res.requested, target)
    assert not np.shares_memory(res.applied, target) and not np.shares_memory(res.requested, target)


@pytest.mark.parametrize("shape", [(12,), (14,), (1, 13), ()])
def test_wrong_shape_raises_naming_expected_shape(shape):
    with pytest.raises(ValueError, match=r"shape \(13,\)"):
        apply_safety(np.zeros(shape), TEST_HOME, LIMITS)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_refused_naming_every_dof(bad):
    target = TEST_HOME.copy()
    target[3] = bad
    target[10] = bad
    res = apply_safety(target, TEST_HOME, LIMITS)
    assert res.refused
    np.testing.assert_array_equal(res.applied, TEST_HOME)
    assert not res.clipped.any()
    text = " ".join(res.reasons)
    assert "DoF 3 (arm_j4)" in text and "DoF 10 (base_y)" in text and "DoF 0 " not in text


def test_out_of_range_clipped_with_value_and_limit_in_reason():
    prev = SPEC.upper - 0.01  # near the upper limits
    prev[3] = SPEC.lower[3] + 0.01
    target = prev.copy()
    target[0] = SPEC.upper[0] + 0.005  # 0.015 above prev: within the step limit, above the range
    target[3] = SPEC.lower[3] - 0.005
    res = apply_safety(target, prev, LIMITS)
    assert not res.refused
    assert res.clipped[0] and res.clipped[3] and res.clipped.sum() == 2
    assert res.applied[0] == SPEC.upper[0] and res.applied[3] == SPEC.lower[3]
    text = "\n".join(res.reasons)
    assert "DoF 0 (arm_j1)" in text and "above upper limit 2.9" in text and "2.905" in text
    assert "DoF 3 (arm_j4)" in text and "below lower limit -3.07" in text


def test_step_limit_clips_to_previous_plus_max_step():
    target = TEST_HOME.copy()
    target[9] += 3 * LIMITS.max_step[9]  # base x: a jump of three periods
    target[7] -= 2 * LIMITS.max_step[7]
    res = apply_safety(target, TEST_HOME, LIMITS)
    assert res.clipped[9] and res.clipped[7] and res.clipped.sum() == 2
    assert res.applied[9] == pytest.approx(TEST_HOME[9] + LIMITS.max_step[9])
    assert res.applied[7] == pytest.approx(TEST_HOME[7] - LIMITS.max_step[7])
    assert any("DoF 9 (base_x)" in r and "max step" in r for r in res.reasons)


def test_step_limit_wins_when_previous_is_outside_range():
    prev = TEST_HOME.copy()
    prev[12] = SPEC.upper[12] + 0.1  # a reading past the torso limit
    res = apply_safety(prev.copy(), prev, LIMITS)
    # the range clip would jump 0.1 m; the step limit allows only max_step toward the range
    assert res.applied[12] == pytest.approx(prev[12] - LIMITS.max_step[12])
    assert res.clipped[12]


def test_random_targets_always_end_inside_range_and_step():
    rng = np.random.default_rng(7)
    prev = TEST_HOME.copy()
    for _ in range(500):
        span = SPEC.upper - SPEC.lower
        target = rng.uniform(SPEC.lower - 0.2 * span, SPEC.upper + 0.2 * span)
        res = apply_safety(target, prev, LIMITS)
        assert np.all(res.applied >= SPEC.lower) and np.all(res.applied <= SPEC.upper)
        assert np.all(np.abs(res.applied - prev) <= LIMITS.max_step * (1 + 1e-12))
        changed = res.applied != target
        np.testing.assert_array_equal(res.clipped, changed)
        assert len(res.reasons) >= int(changed.any())
        prev = res.applied


def test_bad_previous_is_a_programming_error():
    with pytest.raises(ValueError, match="previous"):
        apply_safety(TEST_HOME, np.zeros(5), LIMITS)
    with pytest.raises(ValueError, match="previous"):
        apply_safety(TEST_HOME, np.full(13, np.nan), LIMITS)
