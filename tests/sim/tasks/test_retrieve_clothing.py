"""retrieve_clothing: the cloth mesh, the cloth grip (anchors) and the stage checks on hand-set states (its
expert run is in the task contract, test_task_contract.py)."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient

from sim.experts import grasp_rotation, pose, with_base, with_fingers
from sim.tasks import TaskConfig
from sim.tasks.retrieve_clothing import (
    BASKET_OUTER_HALF, GRIP_PINCH_DEPTH, RetrieveClothing, cloth_triangles, point_triangle_distance, write_cloth_obj,
)
from sim.world import World, WorldConfig


@pytest.fixture()
def world():
    w = World(WorldConfig(task="retrieve_clothing", seed=4, render=False))
    w.reset()
    yield w
    w.close()


def _command(world: World, q: np.ndarray, periods: int) -> None:
    for _ in range(periods):
        world.robot.command(q)


def _robot_over_cloth(world: World, height: float, opening: float = 0.04) -> np.ndarray:
    """Teleport the robot (working pose) so that the pinch point is `height` m above the cloth node nearest
    the cloth's centroid, gripper pointing down, fingers at `opening`; returns that motor vector."""
    task = world.task
    expert = task.make_expert()
    node = task.nodes()[np.argmin(np.linalg.norm(task.nodes() - task.nodes().mean(0), axis=1))]
    q = with_base(task.start_pose(), (node[0] - 0.58, node[1] + 0.12, 0.0))
    sol, ok = expert.ctx.ik(pose(node + [0, 0, height + GRIP_PINCH_DEPTH], grasp_rotation(0.0)), q)
    assert ok
    sol = with_fingers(sol, opening)
    world.robot.reset(sol)
    return sol


def test_cloth_mesh_is_a_grid(tmp_path):
    path = write_cloth_obj(tmp_path / "c.obj", grid=4, size=0.2)
    lines = path.read_text().splitlines()
    assert sum(line.startswith("v ") for line in lines) == 16
    assert sum(line.startswith("f ") for line in lines) == 2 * 3 * 3
    v = np.array([[float(x) for x in line.split()[1:]] for line in lines if line.startswith("v ")])
    np.testing.assert_allclose(v.min(0), [-0.1, -0.1, 0.0])
    np.testing.assert_allclose(v.max(0), [0.1, 0.1, 0.0])
    with pytest.raises(ValueError):
        write_cloth_obj(tmp_path / "bad.obj", grid=1)


def test_point_triangle_distance():
    a, b, c = (np.array([[0.0, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    cases = {(0.2, 0.2, 0.5): 0.5, (0.2, 0.2, -0.3): 0.3, (0.5, -1.0, 0.0): 1.0, (-1.0, -1.0, 0.0): 2 ** 0.5,
             (1.0, 1.0, 0.0): 0.5 ** 0.5, (0.3, 0.0, 0.0): 0.0}
    for point, expected in cases.items():
        assert point_triangle_distance(np.array(point), a, b, c)[0] == pytest.approx(expected), point
    assert cloth_triangles(3).tolist() == [[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4],
                                           [3, 4, 7], [3, 7, 6], [4, 5, 8], [4, 8, 7]]


def test_build_refuses_an_ordinary_world():
    client = BulletClient(pybullet.DIRECT)
    try:
        fake = SimpleNamespace(client=client, table=None, robot=None)
        task = RetrieveClothing(fake, TaskConfig(), np.random.default_rng(0))
        with pytest.raises(RuntimeError, match="RESET_USE_DEFORMABLE_WORLD"):
            task.build()
    finally:
        client.disconnect()


def test_cloth_starts_in_the_basket_with_no_stage(world):
    task = world.task
    assert task.stage_names == ("grasp", "take")
    assert task.inside_fraction() == 1.0
    assert not task.centroid_outside_footprint()
    assert task.update().tolist() == [False, False]
    # the cloth rests on the basket's floor (in the deformable world it collides with the dynamic basket)
    local = task.nodes_in_basket()
    assert local[:, 2].min() > 0.005 and local[:, 2].max() < 0.10


def test_take_is_the_current_state_of_the_cloth(world):
    task, c = world.task, world.client
    com, quat = c.getBasePositionAndOrientation(task.basket_id)
    c.resetBasePositionAndOrientation(task.basket_id, [com[0], com[1] + 0.45, com[2]], quat)  # basket away
    assert task.inside_fraction() == 0.0 and task.centroid_outside_footprint()
    assert task.update()[1]
    c.resetBasePositionAndOrientation(task.basket_id, [com[0], com[1] + BASKET_OUTER_HALF, com[2]], quat)
    assert not task.update()[1]  # half of the cloth back inside: not taken
    c.resetBasePositionAndOrientation(task.basket_id, com, quat)
    assert task.update().tolist() == [False, False]


def test_grip_anchors_the_pinched_cloth_and_releases_it(world):
    task = world.task
    q = _robot_over_cloth(world, height=0.0)
    z0 = task.nodes()[:, 2].mean()
    _command(world, with_fingers(q, 0.0), 12)  # close on the cloth
    assert task.grip.holding and len(task.grip.nodes) == 3  # the nearest triangle's corners
    assert task.update().tolist() == [True, False]
    tcp = task.make_expert().ctx.tcp_pose(q)
    tcp[2, 3] += 0.15
    lifted, ok = task.make_expert().ctx.ik(tcp, q)
    assert ok
    _command(world, with_fingers(lifted, 0.0), 15)
    assert task.nodes()[:, 2].mean() > z0 + 0.05  # the cloth came along
    _command(world, with_fingers(lifted, 0.04), 10)  # open
    assert not task.grip.holding
    assert task.update()[0]  # grasp is latched
    _command(world, with_fingers(lifted, 0.04), 15)
    assert task.nodes()[:, 2].mean() < z0 + 0.05  # dropped back


def test_grip_needs_the_fingers_to_close_on_the_cloth(world):
    task = world.task
    q = _robot_over_cloth(world, height=0.15)
    _command(world, with_fingers(q, 0.0), 12)  # close in the air
    assert not task.grip.holding
    low = _robot_over_cloth(world, height=0.0, opening=0.0)  # closed fingers put down on the cloth
    _command(world, low, 5)
    assert not task.grip.holding
    assert not task.update()[0]



def test_the_expert_presses_its_fingertips_on_the_floor_when_it_pinches():
    """At the pinch the expert's commanded TCP height is well below the height the arm reaches (the
    fingertips rest on the basket's floor): a command learned from it keeps the fingertips down even when
    it is a few millimetres off, where a command at the reached height leaves them above the cloth."""
    from sim.episode import run_task_episode
    from sim.kinematics import ArmKinematics

    w = World(WorldConfig(task="retrieve_clothing", seed=4, render=False))
    kin = ArmKinematics()
    try:
        rows = []

        def on_step(t, obs, action, res, flags):
            reached = float(w.robot.link_pose("r_tcp")[0][2])
            q = np.asarray(action.target, dtype=np.float64)
            commanded = float(kin.chain_to_world(kin.fk(q[:7]), q)[2, 3])
            rows.append((bool(flags[0]), reached, commanded))

        ep = run_task_episode(w, w.task.make_expert(), 150, on_step=on_step)
    finally:
        w.close()
    assert ep.success
    first = [held for held, _, _ in rows].index(True)
    _, reached, commanded = rows[first]
    assert commanded < reached - 0.008, (reached, commanded)


def test_the_anchor_keypoint_is_the_basket_wall_facing_the_robot_in_view_from_every_distance():
    """Task.anchor_keypoints: the outer wall's centre whose normal points nearest to −x (the robot's approach),
    whatever the basket's drawn yaw; projected into both eyes inside the frame from 50 and 150 cm, below
    the garment's centroid (the wall stands in front of it)."""
    for seed in (0, 3):
        for distance in (0.5, 1.5):
            w = World(WorldConfig(task="retrieve_clothing", seed=seed, render=False,
                                  task_config=TaskConfig(start_distance=distance)))
            try:
                w.reset()
                task = w.task
                anchor = task.anchor_keypoints()
                assert anchor.shape == (1, 3)
                p, r = task.basket_frame()
                local = r.T @ (anchor[0] - p)
                assert np.isclose(max(abs(local[0]), abs(local[1])), BASKET_OUTER_HALF * task._scale)
                assert (anchor[0] - p)[0] < -0.8 * BASKET_OUTER_HALF * task._scale       # the side facing the robot
                px = w.robot.project(np.concatenate([task.keypoints(), anchor]))          # (2, 2, 2)
                assert np.all((px > 0) & (px < 1)), px
                assert np.all(px[:, 1, 0] > px[:, 0, 0])                                   # lower in the image
            finally:
                w.close()
