"""scripts/om_grasp_tolerance.py: the expert's grasp against a plan displaced by a known error."""
import numpy as np
import pytest
from script_module import load_script, run_script


def test_the_displaced_task_moves_the_frames_the_expert_plans_from_and_nothing_else():
    tol = load_script("om_grasp_tolerance")
    from sim.world import World, WorldConfig

    with World(WorldConfig(task="open_microwave", seed=0, render=False)) as w:
        w.reset()
        shown = tol.DisplacedTask(w.task, np.array([0.0, 0.05, 0.0]))
        np.testing.assert_allclose(shown.handle_frame()[0] - w.task.handle_frame()[0], [0.0, 0.05, 0.0], atol=1e-12)
        np.testing.assert_allclose(shown.hinge_axis()[0] - w.task.hinge_axis()[0], [0.0, 0.05, 0.0], atol=1e-12)
        assert shown.door_angle() == w.task.door_angle() and shown.body_id == w.task.body_id


def test_no_error_pulls_the_door_open_and_a_miss_by_far_more_than_the_fingers_does_not():
    tol = load_script("om_grasp_tolerance")
    assert tol.run("depth", 0.0, 0)[:2] == (True, True)
    assert tol.run("lateral", 0.08, 0)[1] is False


def test_bad_input_is_one_line():
    tol = load_script("om_grasp_tolerance")
    with pytest.raises(ValueError, match="comma-separated list of metres"):
        tol.parse_errors("a,b")
    r = run_script("om_grasp_tolerance", "--errors", "0.5")
    assert r.returncode != 0 and "within ±0.2" in r.stderr and "Traceback" not in r.stderr
    r = run_script("om_grasp_tolerance", "--opening", "0.05")
    assert r.returncode != 0 and "--opening" in r.stderr and "Traceback" not in r.stderr
