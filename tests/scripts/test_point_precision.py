"""scripts/point_precision.py: how much of the keypoint's spread over episodes the attention point explains."""
import numpy as np
import pytest
from script_module import load_script


def test_a_point_that_moves_with_the_keypoint_explains_it_and_a_fixed_one_does_not():
    pp = load_script("point_precision")
    rng = np.random.default_rng(0)
    kp = rng.uniform(0.3, 0.7, 40)
    spread, res = pp.unexplained(0.5 * kp + 0.1, kp)  # any gain and offset: a line fits it
    assert spread == pytest.approx(kp.std()) and res < 1e-9
    spread, res = pp.unexplained(np.full(40, 0.5), kp)
    assert res == pytest.approx(spread)
    _, res = pp.unexplained(kp + rng.normal(0, 0.05, 40), kp)  # a noisy point leaves part of it
    assert 0.2 * kp.std() < res < kp.std()


def test_the_table_reads_rows_and_columns_apart_in_input_pixels():
    """A point that follows the keypoint's column but not its row: columns explained, rows not; the
    spread is reported in pixels of the model's input (row × H, column × W)."""
    pp = load_script("point_precision")
    rng = np.random.default_rng(1)
    e, t = 30, 5
    kp = rng.uniform(0.3, 0.7, (e, t, 2, 1, 2))
    pts = np.zeros((e, t, 2, 3, 2))
    pts[..., 0, 1] = kp[..., 0, 1]          # point 0 follows the column only
    pts[..., 0, 0] = 0.5
    rows = pp.precision_table(pts, kp, steps=[0, 4], size=(32, 64))
    assert len(rows) == 2 * 1 * 2 * 2      # eyes × keypoints × steps × axes
    for r in rows:
        assert r["spread_px"] == pytest.approx(kp[:, r["step"], 0 if r["eye"] == "left" else 1, 0,
                                                  0 if r["axis"] == "row" else 1].std() * (32 if r["axis"] == "row" else 64))
        if r["axis"] == "col":
            assert r["unexplained_px"] < 1e-6 and r["explained"] == pytest.approx(1.0)
        else:
            assert r["unexplained_px"] == pytest.approx(r["spread_px"]) and r["explained"] == pytest.approx(0.0)
    with pytest.raises(ValueError, match="step 9 is past"):
        pp.precision_table(pts, kp, steps=[9], size=(32, 64))


def test_too_few_episodes_are_refused():
    pp = load_script("point_precision")
    with pytest.raises(ValueError, match="E >= 3"):
        pp.unexplained(np.zeros(2), np.zeros(2))


@pytest.mark.parametrize("count", ["-2", "0", "2"])
def test_an_episode_count_below_three_is_a_one_line_error(count, capsys):
    """A negative count used to slice the list from the end and run on all but the last episodes."""
    pp = load_script("point_precision")
    import sys
    argv, sys.argv = sys.argv, ["point_precision.py", "--policy", "x", "--data", "y", "--episodes", count]
    try:
        with pytest.raises(SystemExit, match="--episodes must be at least 3"):
            pp.main()
    finally:
        sys.argv = argv
