"""scripts/state_probe.py: how much of the objects' place in this episode the recurrent state holds."""
import numpy as np
import pytest
from script_module import load_script, run_script, tk_policy_on, write_task_episode


def test_a_state_that_holds_the_feature_explains_it_and_one_that_does_not_explains_nothing():
    sp = load_script("state_probe")
    rng = np.random.default_rng(0)
    n, h = 400, 8
    x = rng.normal(size=(2 * n, h))
    held = x @ rng.normal(size=h)                    # a linear function of the state
    y = np.c_[held, rng.normal(size=2 * n), held]    # feature 1 is noise the state does not hold
    m = np.ones_like(y, dtype=bool)
    m[:, 2] = False
    m[:5, 2] = m[n:n + 5, 2] = True                  # feature 2: too few rows to say
    r2_train, r2_val = sp.ridge_r2(x[:n], y[:n], m[:n], x[n:], y[n:], m[n:])
    assert r2_val[0] > 0.99 and r2_train[0] > 0.99
    assert r2_val[1] < 0.05 and r2_train[1] < 0.1
    assert np.isnan(r2_val[2]) and np.isnan(r2_train[2])


@pytest.mark.parametrize("args,message", [
    (["--from-step", "5", "--to-step", "5"], "need 0 ≤ --from-step < --to-step"),
    (["--data", "nowhere"], "nowhere"),
])
def test_bad_arguments_are_one_line_errors(tmp_path, args, message):
    r = run_script("state_probe", *tk_policy_on(tmp_path), *args)
    assert r.returncode != 0 and message in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize("script", ["state_probe", "point_precision"])
def test_another_tasks_demonstrations_are_refused(tmp_path, script):
    """Episode names alone would match any collection: the dataset's task must be the checkpoint's."""
    write_task_episode(tmp_path, "place_coffee")
    r = run_script(script, *tk_policy_on(tmp_path))
    assert r.returncode != 0 and "holds place_coffee demonstrations" in r.stderr and "take_kettle" in r.stderr


@pytest.mark.parametrize("script", ["state_probe", "point_precision"])
def test_a_truncated_episode_is_a_one_line_error(tmp_path, script):
    path = next(write_task_episode(tmp_path, "take_kettle").glob("episode_*.npz"))
    path.write_bytes(path.read_bytes()[:200])
    r = run_script(script, *tk_policy_on(tmp_path))
    assert r.returncode != 0 and "truncated episode file" in r.stderr and "Traceback" not in r.stderr
