"""open_microwave: the door model and the stage checks on hand-set states (its expert run: test_task_contract.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from robot_hal.interface import BASE_YAW
from sim.experts import pose, with_base, with_fingers
from sim.tasks import TaskConfig
from sim.tasks.open_microwave import OpenMicrowave
from sim.world import World, WorldConfig


@pytest.fixture()
def world():
    w = World(WorldConfig(task="open_microwave", seed=5, render=False))
    w.reset()
    yield w
    w.close()


def _set_door(task: OpenMicrowave, angle: float) -> None:
    task.client.resetJointState(task.body_id, task.hinge_joint, angle, 0.0)


def _step(world: World, n: int) -> None:
    for _ in range(n):
        world.client.stepSimulation()


def _robot_at_handle(world: World, opening: float) -> None:
    """Teleport the robot to the working pose with the TCP on the handle bar, fingers at `opening` each."""
    task = world.task
    expert = task.make_expert()
    yaw = float(task.start_pose()[BASE_YAW])
    q = with_base(task.start_pose(), expert._work_base(yaw))
    p, r = task.handle_frame()
    sol, ok = expert.ctx.ik(pose(p, r) @ expert._grasp_options(yaw)[0], q)
    assert ok
    world.robot.reset(with_fingers(sol, opening))
    world.client.performCollisionDetection()


def test_pull_is_the_current_door_angle(world):
    task = world.task
    for degrees, expected in ((0, False), (55, False), (65, True), (100, True)):
        _set_door(task, math.radians(degrees))
        assert task.update()[1] == expected, degrees
    _set_door(task, math.radians(30))  # pull is a state, not latched
    assert not task.update()[1]


def test_door_stays_where_it_is_left(world):
    task = world.task
    _set_door(task, 1.0)
    _step(world, 240)
    assert task.door_angle() == pytest.approx(1.0, abs=0.01)
    # a push makes it swing a little and stop (friction + damping), not swing freely
    task.client.resetJointState(task.body_id, task.hinge_joint, 1.0, 1.0)
    _step(world, 240)
    moved = task.door_angle() - 1.0
    assert 0.01 < moved < 0.5
    assert abs(task.client.getJointState(task.body_id, task.hinge_joint)[1]) < 1e-3


def test_handle_frame_predicts_the_arc(world):
    task = world.task
    for angle in (0.4, 1.2):
        p_pred, r_pred = task.handle_frame(angle)
        _set_door(task, angle)
        p, r = task.handle_frame()
        np.testing.assert_allclose(p_pred, p, atol=1e-6)
        np.testing.assert_allclose(r_pred, r, atol=1e-6)
    # opening swings the handle toward the robot (-x) about the hinge, at a constant radius
    point, axis = task.hinge_axis()
    _set_door(task, 0.0)
    closed, _ = task.handle_frame()
    opened, _ = task.handle_frame(math.radians(80))
    assert opened[0] < closed[0] - 0.2
    radius = lambda x: np.linalg.norm(np.cross(x - point, axis))  # noqa: E731
    assert radius(opened) == pytest.approx(radius(closed), abs=1e-6)


def test_insert_needs_finger_contact_at_the_handle_and_latches(world):
    task = world.task
    _robot_at_handle(world, 0.03)  # fingers open around the bar: at the handle, but not touching
    assert task.tcp_at_handle()
    assert not task.fingers_touch_door()
    assert not task.update()[0]
    _robot_at_handle(world, 0.008)  # fingers squeezing the bar (r = 12 mm)
    assert task.fingers_touch_door()
    assert task.update()[0]
    world.robot.reset(task.start_pose())  # far away again: insert stays latched
    world.client.performCollisionDetection()
    assert not task.tcp_at_handle()
    assert task.update()[0]


def test_yaw_and_position_are_randomized_from_the_seed():
    poses = []
    for seed in (0, 1):
        with World(WorldConfig(task="open_microwave", seed=seed, render=False)) as w:
            p, r = w.task.handle_frame(0.0)
            poses.append(np.concatenate([p, r.ravel()]))
    assert not np.allclose(poses[0], poses[1])
    with World(WorldConfig(task="open_microwave", seed=0, render=False,
                           task_config=TaskConfig(position_jitter=0.0, yaw_jitter=0.0))) as w:
        _, r = w.task.handle_frame(0.0)
        np.testing.assert_allclose(r, np.eye(3), atol=1e-9)  # no yaw jitter: the door faces the robot


def test_working_pose_and_approach_follow_the_handle_not_the_microwave_yaw():
    """The expert's drive is a function of what the cameras see: two microwaves whose handles stand at the
    same place but whose yaws differ by the whole ±0.2 rad jitter give the same working base pose and the
    same approach direction (the bar is a vertical cylinder); the handle's place moves the base one for one."""
    worlds = {}
    for yaw in (-0.2, 0.2):
        w = World(WorldConfig(task="open_microwave", seed=0, render=False,
                              task_config=TaskConfig(position_jitter=0.0, yaw_jitter=0.0)))
        w.reset()
        task = w.task
        p, _ = task.handle_frame(0.0)
        pos, _ = task.client.getBasePositionAndOrientation(task.body_id)
        task.client.resetBasePositionAndOrientation(task.body_id, pos, task.client.getQuaternionFromEuler([0, 0, yaw]))
        moved, _ = task.handle_frame(0.0)  # turning about the footprint moves the handle: put it back in place
        task.client.resetBasePositionAndOrientation(task.body_id, np.array(pos) + p - moved,
                                                    task.client.getQuaternionFromEuler([0, 0, yaw]))
        worlds[yaw] = w
    bases, approaches = [], []
    for yaw, w in worlds.items():
        expert, p_r = w.task.make_expert(), w.task.handle_frame()
        base = expert._work_base(0.0)
        grasp = pose(*p_r) @ expert._grasp_options(0.0)[0]
        bases.append(base)
        approaches.append(grasp[:3, 2])
        assert base[2] == 0.0  # the robot keeps its heading
        np.testing.assert_allclose(grasp[:3, 2], [1.0, 0.0, 0.0], atol=1e-9)  # along the heading, into the door
        w.close()
    np.testing.assert_allclose(bases[0], bases[1], atol=1e-9)
    with World(WorldConfig(task="open_microwave", seed=0, render=False,
                           task_config=TaskConfig(position_jitter=0.0, yaw_jitter=0.0, object_offset=(0.0, 0.05)))) as w:
        shifted = w.task.make_expert()._work_base(0.0)
    np.testing.assert_allclose(shifted[:2] - bases[0][:2], [0.0, 0.05], atol=1e-6)


def test_an_expert_reset_at_the_handle_regrasps_and_pulls_the_door_open():
    """A DAgger takeover after the learner's reach: reset with the TCP at the handle, the expert does not
    drive back to the working pose but opens, centres the bar between the pads, closes and pulls."""
    from sim.episode import run_task_episode
    from studies.dagger import TakeoverPolicy

    def first_at_handle():
        with World(WorldConfig(task="open_microwave", seed=2, render=False)) as w:
            at = []
            run_task_episode(w, w.task.make_expert(), 150, on_step=lambda t, *a: at.append(w.task.tcp_at_handle()))
            return at.index(True)
    k = first_at_handle() + 1
    with World(WorldConfig(task="open_microwave", seed=2, render=False)) as w:
        taker = TakeoverPolicy(w.task.make_expert(), w.task.make_expert(), k)
        phases = []
        ep = run_task_episode(w, taker, 150, on_step=lambda t, *a: phases.append(taker.expert.phase))
        assert phases[k] == "open" and "drive" not in phases[k:] and "pull" in phases[k:]
        assert ep.flags[-1].all()  # inserted and pulled past 60 degrees
