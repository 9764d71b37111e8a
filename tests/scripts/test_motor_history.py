"""scripts/motor_history.py: teacher-forced against free-running predictions on demonstrations."""
import numpy as np
import pytest
from script_module import load_script, run_script, tk_policy_on, write_task_episode


def test_follow_tells_a_prediction_that_follows_from_one_that_ignores_or_over_responds():
    mh = load_script("motor_history")
    rng = np.random.default_rng(0)
    demo = rng.normal(size=(20, 3)) * 0.1 + 0.5
    assert mh.follow(demo, demo + 0.2) == pytest.approx((float(np.sqrt(((demo - demo.mean(0)) ** 2).mean())), 1.0, 1.0))
    _, r2, slope = mh.follow(demo, np.full_like(demo, 0.5))            # the mean demonstration, whatever happens
    assert r2 == pytest.approx(0.0) and slope == pytest.approx(0.0)
    _, r2, slope = mh.follow(demo, 2 * demo)                            # twice the response
    assert slope == pytest.approx(2.0) and r2 == pytest.approx(0.0)
    spread, r2, slope = mh.follow(np.full((5, 2), 0.3), rng.normal(size=(5, 2)))
    assert spread == 0.0 and np.isnan(r2) and np.isnan(slope)          # nothing to follow


@pytest.mark.parametrize("args,message", [
    (["--steps", "0,20"], "--steps must be ≥ 1"),
    (["--steps", "twenty"], "comma-separated whole numbers"),
])
def test_bad_arguments_are_one_line_errors(tmp_path, args, message):
    r = run_script("motor_history", *tk_policy_on(tmp_path), *args)
    assert r.returncode != 0 and message in r.stderr and "Traceback" not in r.stderr


def test_another_tasks_demonstrations_and_too_short_episodes_are_refused(tmp_path):
    write_task_episode(tmp_path / "pc", "place_coffee")
    run = lambda data, *extra: run_script("motor_history", *tk_policy_on(data), *extra)  # noqa: E731
    r = run(tmp_path / "pc")
    assert r.returncode != 0 and "holds place_coffee demonstrations" in r.stderr
    r = run(tmp_path / "tk-none")
    assert r.returncode != 0 and "Traceback" not in r.stderr
    write_task_episode(tmp_path / "tk", "take_kettle")
    r = run(tmp_path / "tk", "--all")
    assert r.returncode != 0 and "at least 3" in r.stderr
