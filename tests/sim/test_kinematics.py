"""sim.kinematics: FK and Jacobian agree with PyBullet and finite differences; DLS IK reaches reachable targets."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import pytorch_kinematics as pk

from robot_hal.pybullet_robot import PyBulletRobot
from robot_hal.urdf_spec import DEFAULT_URDF, HOME_POSE, load_robot_spec
from sim.kinematics import ArmKinematics, IKConfig, plain_urdf_text, rotation_error


@pytest.fixture(scope="module")
def arm():
    return ArmKinematics()


@pytest.fixture(scope="module")
def twin():
    r = PyBulletRobot(render=False)
    yield r
    r.close()


def _random_motor(rng: np.random.Generator, arm: ArmKinematics) -> np.ndarray:
    m = HOME_POSE.copy()
    m[:7] = rng.uniform(arm.lower, arm.upper)
    m[9:11] = rng.uniform(-2.0, 2.0, 2)
    m[11] = rng.uniform(-3.0, 3.0)
    m[12] = rng.uniform(0.0, 0.3)
    return m


def _pose(client, pos, quat) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = np.array(client.getMatrixFromQuaternion(quat)).reshape(3, 3)
    t[:3, 3] = pos
    return t


def test_fk_agrees_with_pybullet_for_random_arm_and_base_poses(arm, twin):
    rng = np.random.default_rng(11)
    for _ in range(8):
        m = _random_motor(rng, arm)
        twin.reset(m)
        world_tcp = _pose(twin.client, *twin.link_pose("r_tcp"))
        ours = arm.chain_to_world(arm.fk(m[:7]), m)
        assert np.abs(ours[:3, 3] - world_tcp[:3, 3]).max() < 1e-3
        assert np.linalg.norm(rotation_error(ours[:3, :3], world_tcp[:3, :3])) < 1e-3
        torso = _pose(twin.client, *twin.link_pose("torso_link"))
        np.testing.assert_allclose(arm.chain_base_in_world(m), torso, atol=1e-6)


def test_world_to_chain_inverts_chain_to_world(arm):
    rng = np.random.default_rng(2)
    m = _random_motor(rng, arm)
    pose = arm.fk(m[:7])
    np.testing.assert_allclose(arm.world_to_chain(arm.chain_to_world(pose, m), m), pose, atol=1e-12)


def test_jacobian_matches_finite_differences(arm):
    rng = np.random.default_rng(5)
    eps = 1e-6
    for _ in range(3):
        q = rng.uniform(arm.lower + 0.1, arm.upper - 0.1)
        jac, t0 = arm.jacobian(q), arm.fk(q)
        assert jac.shape == (6, 7) and jac.dtype == np.float64
        num = np.zeros((6, 7))
        for i in range(7):
            t1 = arm.fk(q + eps * np.eye(7)[i])
            num[:3, i] = (t1[:3, 3] - t0[:3, 3]) / eps
            num[3:, i] = rotation_error(t1[:3, :3], t0[:3, :3]) / eps
        np.testing.assert_allclose(jac, num, atol=1e-5)


def test_ik_reaches_reachable_random_poses_from_a_nearby_warm_start(arm):
    rng = np.random.default_rng(7)
    for _ in range(40):
        q_true = rng.uniform(arm.lower, arm.upper)
        goal = arm.fk(q_true)
        q0 = np.clip(q_true + rng.uniform(-0.4, 0.4, 7), arm.lower, arm.upper)
        q, ok, pos_err, rot_err = arm.ik(goal, q0)
        reached = arm.fk(q)
        assert np.linalg.norm(reached[:3, 3] - goal[:3, 3]) < 2e-3, (ok, pos_err)
        assert np.linalg.norm(rotation_error(goal[:3, :3], reached[:3, :3])) < 1e-2, (ok, rot_err)
        assert np.all(q >= arm.lower) and np.all(q <= arm.upper)


def test_position_only_ik_from_home_reaches_the_workspace(arm):
    """Table-top positions in front of the robot (FK of configurations around home), solved from home."""
    rng = np.random.default_rng(8)
    pos_only = IKConfig(orientation_weight=0.0)
    failures = 0
    for _ in range(30):
        q_true = np.clip(HOME_POSE[:7] + rng.uniform(-0.6, 0.6, 7), arm.lower, arm.upper)
        goal = arm.fk(q_true)
        q, ok, pos_err, _ = arm.ik(goal, HOME_POSE[:7], pos_only)
        assert ok == (pos_err <= pos_only.pos_tol)
        failures += not (np.linalg.norm(arm.fk(q)[:3, 3] - goal[:3, 3]) < 2e-3)
    assert failures == 0


def test_unreachable_target_reports_no_convergence_within_limits(arm):
    goal = np.eye(4)
    goal[:3, 3] = [3.0, 0.0, 0.0]  # 3 m away: far beyond the 0.82 m reach
    q, ok, pos_err, _ = arm.ik(goal, HOME_POSE[:7])
    assert not ok and pos_err > 2.0
    assert np.all(q >= arm.lower) and np.all(q <= arm.upper)


def test_bad_inputs_are_rejected(arm):
    with pytest.raises(ValueError, match="q7"):
        arm.fk(np.zeros(6))
    with pytest.raises(ValueError, match="4, 4"):
        arm.ik(np.eye(3), HOME_POSE[:7])
    with pytest.raises(ValueError, match="max_iters"):
        IKConfig(max_iters=0)


def test_pytorch_kinematics_reads_the_whole_robot_without_warnings(capsys):
    text = plain_urdf_text(DEFAULT_URDF)
    assert "motion_limits" not in text and "<joint" in text
    chain = pk.build_chain_from_urdf(text)
    assert set(chain.get_joint_parameter_names()) == set(load_robot_spec().names)
    ArmKinematics()
    assert "Unknown" not in capsys.readouterr().err


def test_import_leaves_torch_threads_alone():
    code = ("import torch; torch.set_num_threads(1); import sim.kinematics as k; k.ArmKinematics(); "
            "assert torch.get_num_threads() == 1")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_pybullet_is_not_needed_for_kinematics():
    code = "import sys, sim.kinematics as k; k.ArmKinematics().fk(k.np.zeros(7)); assert 'pybullet' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)
