"""take_kettle: stage checks on hand-set states (its expert run is in the task contract, test_task_contract.py)."""
import numpy as np
import pytest

from sim.tasks import TaskConfig
from sim.tasks.take_kettle import HOLD_STEPS, TakeKettle
from sim.world import World, WorldConfig


@pytest.fixture
def world():
    w = World(WorldConfig(task="take_kettle", seed=0, render=False))
    yield w
    w.close()


def _raise_kettle(world, dz):
    c, task = world.client, world.task
    pos, quat = c.getBasePositionAndOrientation(task.kettle_id)
    c.resetBasePositionAndOrientation(task.kettle_id, [pos[0], pos[1], task.initial["z"] + dz], quat)


def test_untouched_kettle_has_no_stage(world):
    for _ in range(3):
        world.client.stepSimulation()
        assert world.task.update().tolist() == [False, False]
    assert not world.task.handle_held()
    assert abs(world.task.height_gain()) < 0.005


def test_lift_needs_height_held_for_a_second(world):
    task: TakeKettle = world.task
    task.handle_held = lambda: True  # as if the gripper held the handle
    _raise_kettle(world, 0.12)
    for k in range(HOLD_STEPS - 1):
        assert task.update().tolist() == [True, False], k
    assert task.update().tolist() == [True, True]
    task.handle_held = lambda: False  # dropped: lift is gone, the grasp event stays
    assert task.update().tolist() == [True, False]


def test_too_low_lift_fails(world):
    task = world.task
    task.handle_held = lambda: True
    _raise_kettle(world, 0.08)
    for _ in range(2 * HOLD_STEPS):
        flags = task.update()
    assert flags.tolist() == [True, False]


def test_raised_but_not_held_is_no_stage(world):
    _raise_kettle(world, 0.15)
    for _ in range(2 * HOLD_STEPS):
        flags = world.task.update()
    assert flags.tolist() == [False, False]


def test_yaw_is_randomized_within_jitter():
    yaws = []
    for seed in range(4):
        cfg = WorldConfig(task="take_kettle", seed=seed, task_config=TaskConfig(yaw_jitter=0.5), render=False)
        with World(cfg) as w:
            yaws.append(w.task.initial["yaw"])
    from sim.tasks.take_kettle import HANDLE_YAW
    assert np.all(np.abs(np.array(yaws) - HANDLE_YAW) <= 0.5)
    assert np.ptp(yaws) > 0.1


def test_the_expert_takes_one_way_where_it_used_to_flip():
    """Attempts 3 and 12 of `collect --seed 21` share a start × placement cell (−15 cm, 0 cm) and differ only
    by the task's jitter; before the posture rule the expert's arm joint 3 went to −1.55 in one and +0.39
    rad in the other (3.03 rad apart). Headless: the arm trajectory needs no images."""
    from sim.episode import run_task_episode, scenario_world
    from studies.collect import attempt_layout, attempt_spec

    arms = []
    for attempt in (3, 12):
        assert attempt_layout(attempt) == (-0.15, 0.0)
        spec = attempt_spec("take_kettle", attempt, 21, 0.5, *attempt_layout(attempt))
        with scenario_world(spec, render=False, visuals=False) as w:
            ep = run_task_episode(w, w.task.make_expert(), spec.horizon)
            assert ep.success
            arms.append(ep.log.motor[:, :7])
    assert np.abs(arms[0] - arms[1]).max() < 0.6
