"""sim.experts: min-jerk timing, poses, IK to 13-D targets, Cartesian moves and the phase sequencer."""
import math

import numpy as np
import pytest

from robot_hal.pybullet_robot import PyBulletRobot
from robot_hal.urdf_spec import HOME_POSE
from sim.experts import (
    ExpertContext, avoid_limits, grasp_rotation, joint_path, min_jerk, min_jerk_fractions, pose, quat_to_matrix,
    steps_for, translated, wrap_angle,
)
from sim.phases import CartesianMove, GripperMove, Hold, JointMove, PhaseExpert, WaitUntil


def test_min_jerk_profile():
    s = min_jerk(np.linspace(0, 1, 101))
    assert s[0] == 0.0 and s[-1] == 1.0
    assert np.all(np.diff(s) >= 0)
    assert min_jerk(0.5) == pytest.approx(0.5)
    rate = np.gradient(s, 0.01)
    assert rate[0] == pytest.approx(0.0, abs=1e-3) and rate.max() == pytest.approx(1.875, rel=1e-3)
    assert min_jerk_fractions(4)[-1] == 1.0 and len(min_jerk_fractions(4)) == 4
    with pytest.raises(ValueError):
        min_jerk_fractions(0)


@pytest.mark.parametrize("delta", [0.01, 0.3, 2.0])
def test_steps_for_keeps_every_step_under_the_limit(delta):
    rate = np.array([0.05, 0.1])
    d = np.array([delta, -delta / 3])
    n = steps_for(d, rate)
    path = joint_path(np.zeros(2), d, n)
    steps = np.abs(np.diff(np.vstack([np.zeros((1, 2)), path]), axis=0))
    assert np.all(steps <= rate + 1e-12)
    assert np.allclose(path[-1], d)
    if n > 1:  # and not much slower than needed: one step fewer would break the limit
        shorter = joint_path(np.zeros(2), d, n - 1)
        assert np.any(np.abs(np.diff(np.vstack([np.zeros((1, 2)), shorter]), axis=0)) > rate)


def test_grasp_rotation_is_a_top_down_frame():
    for yaw in (-2.2, 0.0, 1.0):
        r = grasp_rotation(yaw)
        assert np.allclose(r.T @ r, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
        assert np.allclose(r[:, 2], [0, 0, -1])  # approach straight down
        assert r[2, 1] == pytest.approx(0.0)  # closing axis horizontal
        assert math.atan2(r[1, 0], r[0, 0]) == pytest.approx(yaw)
    tilted = grasp_rotation(0.0, 0.3)
    assert tilted[2, 2] == pytest.approx(-math.cos(0.3)) and tilted[0, 2] == pytest.approx(math.sin(0.3))
    assert np.allclose(quat_to_matrix([0, 0, math.sin(0.4), math.cos(0.4)])[:2, :2],
                       [[math.cos(0.8), -math.sin(0.8)], [math.sin(0.8), math.cos(0.8)]])
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)


@pytest.fixture(scope="module")
def robot():
    r = PyBulletRobot(render=False)
    yield r
    r.close()


def test_ik_reaches_a_world_pose_and_keeps_the_base(robot):
    ctx = ExpertContext(robot)
    q = np.array(HOME_POSE)
    q[9:12] = (0.1, -0.05, 0.2)
    goal = pose([0.55, -0.2, 0.9], grasp_rotation(-2.0))
    sol, ok = ctx.ik(goal, q, refine=30)
    assert ok
    assert np.array_equal(sol[7:], q[7:])
    assert np.allclose(ctx.tcp_pose(sol), goal, atol=1e-3)
    robot.reset(sol)  # the simulator agrees with the kinematics
    pos, quat = robot.link_pose("r_tcp")
    assert np.allclose(pos, goal[:3, 3], atol=1e-3)
    assert np.allclose(quat_to_matrix(quat), goal[:3, :3], atol=1e-3)


@pytest.mark.parametrize("joint, value", [(2, 2.5), (5, -2.35)])
def test_avoid_limits_moves_joints_inward_on_the_same_pose(robot, joint, value):
    ctx = ExpertContext(robot)
    q = np.array(HOME_POSE)
    q[joint] = value  # a joint close to its limit
    goal_c = ctx.kin.world_to_chain(ctx.tcp_pose(q), q)
    q7, ok = avoid_limits(ctx.kin, goal_c, q[:7], 30, 0.1)
    assert ok
    margin = lambda s: float(np.min(np.minimum(s - ctx.lower[:7], ctx.upper[:7] - s)))  # noqa: E731
    assert margin(q7) > margin(q[:7]) + 0.1
    assert np.allclose(ctx.kin.fk(q7), ctx.kin.fk(q[:7]), atol=2e-3)  # the TCP did not move


def test_cartesian_move_is_a_straight_line_within_step_limits(robot):
    ctx = ExpertContext(robot)
    q = np.array(HOME_POSE)
    start = ctx.tcp_pose(q)
    move = CartesianMove("down", lambda ctx, q: translated(ctx.tcp_pose(q), dx=0.05, dz=-0.1), speed=0.1)
    move.start(ctx, q)
    path = move._path
    assert len(path) >= math.ceil(1.875 * math.hypot(0.05, 0.1) / (0.1 * 0.1))
    pts = np.array([ctx.tcp_pose(p)[:3, 3] for p in path])
    d = np.array([0.05, 0.0, -0.1])
    rel = pts - start[:3, 3]
    along = rel @ d / (d @ d)
    assert np.all(np.diff(along) >= -1e-6) and along[-1] == pytest.approx(1.0, abs=5e-3)
    assert np.max(np.linalg.norm(rel - along[:, None] * d, axis=1)) < 2e-3  # stays on the segment
    steps = np.abs(np.diff(np.vstack([q[None], path]), axis=0))
    assert np.all(steps <= ctx.max_step + 1e-9)
    assert ctx.ik_failures == 0


class _Scripted(PhaseExpert):
    def __init__(self, ctx, flag):
        self.flag = flag
        super().__init__(ctx)

    def phases(self):
        return [
            JointMove("bend", lambda ctx, q: np.concatenate([q[:3], [q[3] - 0.3], q[4:]])),
            GripperMove("close", 0.01),
            WaitUntil("wait", lambda ctx: self.flag["go"], max_steps=3),
            Hold("hold", 2),
        ]


def test_phase_expert_runs_phases_in_order_and_holds_at_the_end(robot):
    obs = robot.reset()
    ctx = ExpertContext(robot)
    flag = {"go": False}
    expert = _Scripted(ctx, flag)
    names, targets = [], []
    for _ in range(40):
        a = expert.step(obs)
        names.append(a.info["phase"])
        targets.append(a.target)
        res = robot.command(a.target)
        assert not res.clipped.any()
        obs = robot.observe()
    order = [n for i, n in enumerate(names) if i == 0 or names[i - 1] != n]
    assert order == ["bend", "close", "wait", "hold", "done"]
    assert names.count("wait") == 3  # the condition never came true: waited max_steps
    assert names.count("hold") == 2
    assert np.allclose(targets[-1][3], HOME_POSE[3] - 0.3) and np.allclose(targets[-1][7:9], 0.01)
    assert np.array_equal(targets[-1], targets[-2])
    # reset starts over; a true condition ends the wait at once
    flag["go"] = True
    obs = robot.reset()
    expert.reset()
    names = []
    for _ in range(40):
        a = expert.step(obs)
        names.append(a.info["phase"])
        robot.command(a.target)
        obs = robot.observe()
    assert "wait" not in names and names[0] == "bend"


def test_a_reference_posture_makes_the_goal_independent_of_the_current_arm(robot):
    """With a posture, ik_goal solves from it: two different current arm poses (one on the posture's mirror
    branch) give the same goal configuration, nearer the posture than the rule without one finds."""
    posture = np.array([1.69, -0.58, -1.56, 1.78, 1.69, -1.63, 0.40])
    goal = pose([0.50, -0.12, 0.88], grasp_rotation(-2.45))
    a, b = np.array(HOME_POSE), np.array(HOME_POSE)
    b[:7] = (1.69, -0.58, 1.56, 1.78, -1.69, -1.63, 0.40)   # the mirror branch of the posture
    ctx = ExpertContext(robot, posture=posture)
    sa, ok_a = ctx.ik_goal(goal, a)
    sb, ok_b = ctx.ik_goal(goal, b)
    assert ok_a and ok_b
    assert np.allclose(sa[:7], sb[:7], atol=1e-9)
    assert np.allclose(ctx.tcp_pose(sa), goal, atol=1e-3)
    free = ExpertContext(robot)
    fa, _ = free.ik_goal(goal, a)
    fb, _ = free.ik_goal(goal, b)
    dist = lambda s: float(np.linalg.norm(s[:7] - posture))  # noqa: E731
    assert dist(sa) <= min(dist(fa), dist(fb)) + 1e-6


def test_posture_is_validated(robot):
    with pytest.raises(ValueError, match="7 finite"):
        ExpertContext(robot, posture=[0.0] * 6)
    with pytest.raises(ValueError, match="outside the arm's joint limits"):
        ExpertContext(robot, posture=[0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0])   # r_j4's lower limit is 0
