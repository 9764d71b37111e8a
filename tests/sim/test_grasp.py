"""sim.grasp: the grasp assist anchors an object squeezed by both fingers and lets go when they open."""
import numpy as np
import pybullet
import pytest

from robot_hal.pybullet_robot import PyBulletRobot
from robot_hal.urdf_spec import HOME_POSE
from sim.experts import ExpertContext, grasp_rotation, pose, translated, with_fingers
from sim.grasp import GraspAssist, GraspAssistConfig, relative_pose

TCP_AT = (0.45, -0.2, 0.85)


@pytest.fixture
def scene():
    """A robot with its open gripper top-down around a 2 cm thick block standing on a fixed pedestal."""
    robot = PyBulletRobot(render=False)
    c = robot.client
    ctx = ExpertContext(robot)
    grasp = pose(TCP_AT, grasp_rotation(-2.0))
    q, ok = ctx.ik(grasp, np.array(HOME_POSE), refine=30)
    assert ok
    robot.reset(q)
    ped_col = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[0.05, 0.05, 0.05])
    pedestal = c.createMultiBody(0, ped_col, basePosition=[TCP_AT[0], TCP_AT[1], TCP_AT[2] - 0.04 - 0.05])
    col = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[0.03, 0.01, 0.04])
    quat = pybullet.getQuaternionFromEuler([0, 0, -2.0])
    block = c.createMultiBody(0.2, col, basePosition=[TCP_AT[0], TCP_AT[1], TCP_AT[2]], baseOrientation=quat)
    c.changeDynamics(block, -1, lateralFriction=0.2)  # slippery: without the assist it would slide out
    assist = GraspAssist(robot, [(block, -1)]).install()
    yield robot, ctx, q, assist, block, pedestal
    robot.close()


def _run(robot, target, periods):
    for _ in range(periods):
        robot.command(target)


def test_open_gripper_does_not_anchor(scene):
    robot, ctx, q, assist, block, _ = scene
    _run(robot, q, 5)
    assert assist.attached is None and not assist.is_holding(block)


def test_squeeze_anchors_lift_carries_open_releases(scene):
    robot, ctx, q, assist, block, _ = scene
    closed = with_fingers(q, 0.005)
    for k in range(8):  # close at the step limit (6 mm per period)
        robot.command(with_fingers(q, max(0.005, 0.04 - 0.006 * (k + 1))))
    _run(robot, closed, 2)
    assert assist.is_holding(block, -1)
    left, right = assist.finger_forces(block)
    assert left >= assist.config.min_normal_force and right >= assist.config.min_normal_force
    hand = (robot.body_id, robot.link_index("r_link7"))
    rel0 = relative_pose(robot.client, hand, (block, -1))
    z0 = robot.client.getBasePositionAndOrientation(block)[0][2]
    lifted, ok = ctx.ik(translated(ctx.tcp_pose(q), dz=0.10), closed)
    assert ok
    for s in np.linspace(0.1, 1.0, 10):
        robot.command(closed + s * (lifted - closed))
    _run(robot, lifted, 5)
    z1 = robot.client.getBasePositionAndOrientation(block)[0][2]
    assert z1 - z0 == pytest.approx(0.10, abs=0.01)
    rel1 = relative_pose(robot.client, hand, (block, -1))
    assert np.allclose(rel0[0], rel1[0], atol=2e-3)  # no slip in the hand
    for k in range(4):
        robot.command(with_fingers(lifted, 0.005 + 0.006 * (k + 1)))
    assert assist.attached is None
    _run(robot, with_fingers(lifted, 0.04), 10)
    z2 = robot.client.getBasePositionAndOrientation(block)[0][2]
    assert z2 < z1 - 0.05  # it fell back onto the pedestal


def test_reset_releases(scene):
    robot, ctx, q, assist, block, _ = scene
    for k in range(8):
        robot.command(with_fingers(q, max(0.005, 0.04 - 0.006 * (k + 1))))
    assert assist.attached is not None
    robot.reset(q)
    robot.command(q)
    assert assist.attached is None
    assert assist.n_attach >= 1


def test_config_validation():
    with pytest.raises(ValueError, match="min_normal_force"):
        GraspAssistConfig(min_normal_force=0)
    with pytest.raises(ValueError, match="attach_substeps"):
        GraspAssistConfig(attach_substeps=0)
