"""open_microwave: the door model and the stage checks on hand-set states (its expert run: test_task_contract.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from robot_hal.interface import BASE_Y, BASE_YAW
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
    q = with_base(task.start_pose(), expert._work_base(task.start_pose()))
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


def test_the_working_pose_is_straight_ahead_whatever_the_microwave_and_the_approach_along_the_heading():
    """The expert's base drives straight ahead: its working pose keeps the start's lateral place and heading
    and stops at one x of the table's frame for every microwave — whatever its position jitter, yaw or
    lateral placement (the arm reaches the handle) — and a start further sideways moves it one for one; the
    grasp approaches along the heading into the door whatever the microwave's yaw (the bar is a vertical
    cylinder)."""
    bases = []
    for seed, cfg in ((0, TaskConfig(position_jitter=0.0, yaw_jitter=0.0)), (1, TaskConfig(position_jitter=0.03, yaw_jitter=0.2)),
                      (2, TaskConfig(position_jitter=0.03, yaw_jitter=0.2, object_offset=(0.0, 0.05)))):
        with World(WorldConfig(task="open_microwave", seed=seed, render=False, task_config=cfg)) as w:
            w.reset()
            expert, q0 = w.task.make_expert(), w.task.start_pose()
            bases.append(expert._work_base(q0))
            grasp = pose(*w.task.handle_frame()) @ expert._grasp_options(float(q0[BASE_YAW]))[0]
            np.testing.assert_allclose(grasp[:3, 2], [1.0, 0.0, 0.0], atol=1e-9)  # along the heading, into the door
    for base in bases:
        np.testing.assert_allclose(base, bases[0], atol=1e-6)
    assert bases[0][1] == 0.0 and bases[0][2] == 0.0  # the start's lateral place and heading kept
    assert 0.3 < bases[0][0] + TaskConfig().start_distance < 0.7  # a drive of about the start distance
    with World(WorldConfig(task="open_microwave", seed=0, render=False, task_config=TaskConfig(lateral_offset=0.15))) as w:
        moved = w.task.make_expert()._work_base(w.task.start_pose())
    np.testing.assert_allclose(moved - bases[0], [0.0, 0.15, 0.0], atol=1e-6)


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


def test_the_pull_moves_the_base_sideways_only_for_a_handle_beyond_the_arms_reach():
    """The base backs off by PULL_BASE_SHIFT over the pull; for a handle further right than PULL_REACH_Y in
    the base frame it also moves right by the excess, continuously in the handle's place."""
    from sim.tasks.open_microwave import PULL_BASE_SHIFT, PULL_REACH_Y

    with World(WorldConfig(task="open_microwave", seed=0, render=False,
                           task_config=TaskConfig(position_jitter=0.0, yaw_jitter=0.0))) as w:
        w.reset()
        expert = w.task.make_expert()
        q = with_base(w.task.start_pose(), expert._work_base(w.task.start_pose()))
        p, _ = w.task.handle_frame(0.0)
        near = q.copy()
        near[BASE_Y] = p[1] - PULL_REACH_Y - 0.05  # the handle 5 cm inside the reach
        assert expert._pull_shift(near) == pytest.approx(PULL_BASE_SHIFT)
        for beyond in (0.01, 0.07):
            far = q.copy()
            far[BASE_Y] = p[1] - PULL_REACH_Y + beyond  # the handle `beyond` m right of the reach
            x, y = expert._pull_shift(far)
            assert x == pytest.approx(PULL_BASE_SHIFT[0]) and y == pytest.approx(PULL_BASE_SHIFT[1] - beyond)
