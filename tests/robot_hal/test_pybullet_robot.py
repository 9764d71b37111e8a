"""robot_hal.pybullet_robot: the twin's joints, observations, tracking, clients, determinism and rendering."""
from __future__ import annotations

import math

import numpy as np
import pybullet
import pytest
from pybullet_utils import bullet_client

from robot_hal.interface import MOTOR_DOF, Observation
from robot_hal.pybullet_robot import CAMERA_HFOV_DEG, PyBulletRobot, RenderSettings
from robot_hal.urdf_spec import HOME_POSE


@pytest.fixture(scope="module")
def robot():
    r = PyBulletRobot()
    yield r
    r.close()


def _pose_matrix(client, pos, quat) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = np.array(client.getMatrixFromQuaternion(quat)).reshape(3, 3)
    t[:3, 3] = pos
    return t


def _project(robot: PyBulletRobot, eye: str, point: np.ndarray) -> tuple[float, float, float]:
    """Pinhole projection (u right, v down, depth) of a world point into an eye's image."""
    t = _pose_matrix(robot.client, *robot.link_pose(f"cam_{eye}_optical"))
    x, y, z = np.linalg.solve(t, np.append(point, 1.0))[:3]
    h, w = robot.image_size
    f = (w / 2) / math.tan(math.radians(CAMERA_HFOV_DEG) / 2)
    return w / 2 + f * x / z, h / 2 + f * y / z, z


def test_exactly_the_13_motor_joints_are_actuated(robot):
    c, body = robot.client, robot.body_id
    moving = {c.getJointInfo(body, i)[1].decode() for i in range(c.getNumJoints(body))
              if c.getJointInfo(body, i)[2] != pybullet.JOINT_FIXED}
    assert moving == set(robot.spec.names)
    assert list(robot.joint_indices) == list(robot.spec.names)
    for name, idx in robot.joint_indices.items():
        assert c.getJointInfo(body, idx)[1].decode() == name


def test_observation_shapes_dtypes_and_ownership(robot):
    obs = robot.reset()
    assert isinstance(obs, Observation)
    for img in (obs.left, obs.right):
        assert img.shape == (128, 256, 3) and img.dtype == np.uint8
        assert img.base is None or img.flags.owndata  # owned, not a view of a backend buffer
        assert img.std() > 5  # a real picture, not a blank
    for arr, n in ((obs.arm_position, 9), (obs.arm_velocity, 9), (obs.base, 4), (obs.base_velocity, 4)):
        assert arr.shape == (n,) and arr.dtype == np.float64
    np.testing.assert_allclose(obs.motor, HOME_POSE, atol=1e-9)
    assert obs.timestamp == 0.0
    obs.left[:] = 0
    assert robot.observe().left.std() > 5


def test_commanded_target_is_tracked_and_time_advances(robot):
    robot.reset()
    target = HOME_POSE.copy()
    target[:7] += [0.25, -0.2, 0.3, 0.3, -0.4, 0.3, 0.5]
    target[7:9] = 0.01
    target[9:13] += [0.3, -0.2, 0.4, 0.08]
    for _ in range(20):
        res = robot.command(target)
    assert not res.refused and not res.clipped.any()  # the last steps are within the step limit
    obs = robot.observe()
    err = np.abs(obs.motor - target)
    assert err[:7].max() < 5e-3, err  # rad
    assert err[7:11].max() < 2e-3, err  # m
    assert err[11] < 5e-3 and err[12] < 2e-3, err
    assert obs.timestamp == pytest.approx(20 * robot.control_period)
    pos, _ = robot.link_pose("base_link")
    np.testing.assert_allclose(pos[:2], target[9:11], atol=2e-3)  # odometry frame == world frame


def test_refused_and_missing_targets_hold_the_robot(robot):
    robot.reset()
    bad = HOME_POSE.copy()
    bad[3] = np.nan
    res = robot.command(bad)
    assert res.refused
    np.testing.assert_array_equal(res.applied, HOME_POSE)
    res = robot.command(None)
    assert res.requested is None and not res.refused
    obs = robot.observe()
    np.testing.assert_allclose(obs.motor, HOME_POSE, atol=3e-3)  # holds against gravity
    assert obs.timestamp == pytest.approx(2 * robot.control_period)


def test_step_hooks_run_after_every_substep(robot):
    robot.reset()
    times: list[float] = []
    robot.step_hooks.append(lambda: times.append(robot.sim_time))
    try:
        robot.command(None)
    finally:
        robot.step_hooks.clear()
    assert len(times) == robot.servo.ticks_per_period
    np.testing.assert_allclose(np.diff(times), robot.servo_period)


def test_two_robots_have_independent_clients():
    a, b = PyBulletRobot(render=False), PyBulletRobot(render=False)
    try:
        assert a.client._client != b.client._client
        a.reset()
        b.reset()
        target = HOME_POSE.copy()
        target[9] += 0.05
        for _ in range(10):
            a.command(target)
        assert a.observe().base[0] == pytest.approx(0.05, abs=2e-3)
        assert b.observe().base[0] == 0.0
    finally:
        a.close()
        b.close()
        a.close()  # idempotent


def _rollout() -> list[Observation]:
    r = PyBulletRobot(image_size=(64, 128))
    try:
        out = [r.reset()]
        for k in range(4):
            t = HOME_POSE.copy()
            t[:7] += 0.05 * (k + 1)
            t[9] += 0.03 * (k + 1)
            r.command(t)
            out.append(r.observe())
        return out
    finally:
        r.close()


def test_same_commands_give_bit_identical_observations():
    first, second = _rollout(), _rollout()
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a.left, b.left)
        np.testing.assert_array_equal(a.right, b.right)
        np.testing.assert_array_equal(a.motor, b.motor)
        assert a.timestamp == b.timestamp
    assert not np.array_equal(first[0].left, first[-1].left)  # the robot moved in view


def test_both_eyes_see_the_workspace_and_the_gripper_with_positive_disparity(robot):
    robot.reset()
    h, w = robot.image_size
    tcp, _ = robot.link_pose("r_tcp")
    for point in (np.array([0.62, 0.0, 0.72]), np.array([0.45, 0.0, 0.72]), tcp):  # table centre, near part, gripper
        (ul, vl, zl), (ur, vr, zr) = _project(robot, "left", point), _project(robot, "right", point)
        assert zl > 0 and zr > 0
        for u, v in ((ul, vl), (ur, vr)):
            assert 0 <= u < w and 0 <= v < h, (point, u, v)
        assert ul > ur  # the left eye sees a point further right
        assert vl == pytest.approx(vr, abs=0.5)  # rectified pair: same row


def test_rendered_marker_appears_where_the_pinhole_model_says(robot):
    robot.reset()
    c = robot.client
    point = np.array([0.6, -0.1, 0.8])
    vis = c.createVisualShape(pybullet.GEOM_SPHERE, radius=0.015, rgbaColor=[0, 1, 0, 1])
    marker = c.createMultiBody(0, -1, vis, basePosition=point.tolist())
    try:
        left, right = robot.render_stereo()
    finally:
        c.removeBody(marker)
    for eye, img in (("left", left), ("right", right)):
        mask = (img[:, :, 1] > 150) & (img[:, :, 0] < 80) & (img[:, :, 2] < 80)
        assert mask.sum() > 3, eye
        rows, cols = np.nonzero(mask)
        u, v, _ = _project(robot, eye, point)
        assert abs(cols.mean() + 0.5 - u) < 1.5 and abs(rows.mean() + 0.5 - v) < 1.5, (eye, cols.mean(), u, rows.mean(), v)


def test_render_settings_change_the_image(robot):
    robot.reset()
    try:
        bright = robot.render_stereo()[0].astype(float).mean()
        robot.set_render_settings(RenderSettings(ambient=0.25, diffuse=0.15))
        dark = robot.render_stereo()[0].astype(float).mean()
        assert dark < bright - 20
        robot.set_render_settings(RenderSettings(light_color=(1.0, 0.3, 0.3)))
        tinted = robot.render_stereo()[0].astype(float)
        assert tinted[:, :, 0].mean() > tinted[:, :, 2].mean() + 10
        behind = (-0.6, 0.2, 1.0)  # light from behind the robot: the arm's shadow falls on the floor in view
        robot.set_render_settings(RenderSettings(light_direction=behind))
        plain = robot.render_stereo()[0]
        robot.set_render_settings(RenderSettings(light_direction=behind, shadow=True))
        shadowed = robot.render_stereo()[0]
        assert (np.abs(shadowed.astype(int) - plain).sum(axis=2) > 30).sum() > 50  # the arm casts a shadow
        robot.set_render_settings(RenderSettings(light_direction=behind))
        np.testing.assert_array_equal(robot.render_stereo()[0], plain)  # settings are not sticky
    finally:
        robot.set_render_settings(RenderSettings())


def test_pixel_noise_comes_only_from_the_given_generator(robot):
    robot.reset()
    try:
        clean = robot.render_stereo()[0]
        with pytest.raises(ValueError, match="Generator"):
            robot.set_render_settings(RenderSettings(noise_std=4.0), None)
        robot.set_render_settings(RenderSettings(noise_std=4.0), np.random.default_rng(3))
        a = robot.render_stereo()[0]
        robot.set_render_settings(RenderSettings(noise_std=4.0), np.random.default_rng(3))
        b = robot.render_stereo()[0]
        np.testing.assert_array_equal(a, b)
        diff = a.astype(float) - clean
        assert 2.5 < diff.std() < 5.0
    finally:
        robot.set_render_settings(RenderSettings())


def test_render_settings_are_validated():
    with pytest.raises(ValueError, match="renderer"):
        RenderSettings(renderer="opengl")
    with pytest.raises(ValueError, match="ambient"):
        RenderSettings(ambient=-0.1)
    with pytest.raises(ValueError, match="light_color"):
        RenderSettings(light_color=(2.0, 1.0, 1.0))
    with pytest.raises(ValueError, match=r"scene\.toml: unknown key 'glow'; allowed render settings: \['renderer'"):
        RenderSettings.from_dict({"glow": 1.0}, source="scene.toml")
    with pytest.raises(ValueError, match=r"scene\.toml: RenderSettings\.ambient: expected a finite number"):
        RenderSettings.from_dict({"ambient": float("inf")}, source="scene.toml")
    assert RenderSettings.from_dict({"shadow": True, "light_direction": [0, 0, 1]}).light_direction == (0.0, 0.0, 1.0)


def test_render_false_gives_zero_images_of_the_right_shape():
    r = PyBulletRobot(render=False, image_size=(32, 48))
    try:
        obs = r.reset()
        assert obs.left.shape == obs.right.shape == (32, 48, 3)
        assert obs.left.dtype == np.uint8 and not obs.left.any() and not obs.right.any()
    finally:
        r.close()


def test_attached_robot_leaves_the_client_to_its_owner():
    c = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
    try:
        c.setTimeStep(1 / 100)
        with pytest.raises(ValueError, match="time step"):
            PyBulletRobot(client=c, render=False)
        c.setTimeStep(1 / 240)
        r = PyBulletRobot(client=c, render=False)
        assert r.floor_id is None
        r.reset()
        r.command(None)
        r.close()
        assert c.getNumBodies() >= 1  # still connected and usable
        with pytest.raises(RuntimeError, match="closed"):
            r.observe()
    finally:
        c.disconnect()


def test_reset_rejects_a_home_outside_the_limits(robot):
    home = HOME_POSE.copy()
    home[12] = 0.5
    with pytest.raises(ValueError, match="torso_lift"):
        robot.reset(home)
    with pytest.raises(ValueError, match=str(MOTOR_DOF)):
        robot.reset(np.zeros(5))


def test_gripper_holds_a_cube_while_the_torso_lifts_and_the_base_drives():
    r = PyBulletRobot(render=False)
    try:
        q = HOME_POSE.copy()
        q[:7] = [0.6, 0.0, 0.0, 1.2, 0.0, -1.8, 0.0]  # sagittal pitches sum to 0: the gripper points down
        q[12] = 0.1
        r.reset(q)
        c = r.client
        tcp, _ = r.link_pose("r_tcp")
        half = 0.02
        cube = c.createMultiBody(0.1, c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[half] * 3), -1,
                                 basePosition=tcp.tolist())
        top = tcp[2] - half
        c.createMultiBody(0, c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[0.05, 0.05, top / 2]), -1,
                          basePosition=[tcp[0], tcp[1], top / 2])  # a pedestal under the cube
        target = q.copy()
        target[7:9] = 0.0  # close
        for _ in range(10):
            r.command(target)
        assert r.finger_contacts(cube) == (True, True)
        np.testing.assert_allclose(r.observe().arm_position[7:9].sum(), 2 * half, atol=2e-3)  # stopped by the cube
        z0 = c.getBasePositionAndOrientation(cube)[0][2]
        target[12] = 0.25  # lift 15 cm, then back away and turn
        for _ in range(25):
            r.command(target)
        target[9], target[11] = -0.3, 0.5
        for _ in range(30):
            r.command(target)
        assert c.getBasePositionAndOrientation(cube)[0][2] - z0 > 0.14
        assert r.finger_contacts(cube) == (True, True)
        np.testing.assert_allclose(r.observe().base, target[9:13], atol=5e-3)
    finally:
        r.close()


def test_egl_renderer_draws_the_same_scene_when_available():
    tiny = PyBulletRobot(image_size=(64, 128))
    try:
        egl = PyBulletRobot(image_size=(64, 128), render_settings=RenderSettings(renderer="egl"))
    except RuntimeError as e:
        tiny.close()
        pytest.skip(f"EGL unavailable: {e}")
    try:
        a, b = tiny.reset().left.astype(float), egl.reset().left.astype(float)
        assert b.std() > 5
        assert np.abs(a - b).mean() < 30  # same scene, slightly different shading
        with pytest.raises(RuntimeError, match="when the robot is built"):
            tiny.set_render_settings(RenderSettings(renderer="egl"))
    finally:
        tiny.close()
        egl.close()


def test_backing_off_shrinks_the_scene_about_the_drive_focus_above_the_image(robot):
    """PyBulletRobot.drive_focus: the head camera is pitched down, so a scene seen from 1 m further back along
    the base's heading is the near view shrunk about the horizon straight ahead (above the frame), one scale
    on both image axes for each point — and not about the image centre (what a centred zoom-out assumes)."""
    home = np.array(HOME_POSE)
    robot.reset(home)
    focus = robot.drive_focus()
    assert np.all(focus[:, 0] < 0) and np.allclose(focus[:, 1], 0.5, atol=1e-6)
    points = np.array([[0.62, 0.0, 0.72], [0.7, -0.15, 0.8], [0.55, 0.12, 0.75], [0.8, 0.2, 0.9]])
    near = robot.project(points)
    back = home.copy()
    back[9] -= 1.0
    try:
        robot.reset(back)
        assert np.allclose(robot.drive_focus(), focus, atol=1e-6)           # a translation leaves it
        far = robot.project(points)
    finally:
        robot.reset()
    assert np.all((near >= 0) & (near <= 1)) and np.all((far >= 0) & (far <= 1))
    off_centre = []
    for e in range(2):
        s = (far[e] - focus[e]) / (near[e] - focus[e])                      # (K, 2): rows, cols
        assert np.all((s > 0.3) & (s < 0.9))
        assert np.allclose(s[:, 0], s[:, 1], atol=0.01), s                  # on the ray from the focus
        c = (far[e] - 0.5) / (near[e] - 0.5)
        off_centre.append(np.abs(c[:, 0] - c[:, 1]).max())
    assert max(off_centre) > 0.2                                            # the centre is not that point


def test_self_mask_is_where_the_robot_sees_its_own_arm(robot):
    """PyBulletRobot.self_mask: the pixels of its own body; a raised arm leaves the lower frame, nothing else does."""
    robot.reset()
    mask = robot.self_mask()
    h, w = robot.image_size
    assert mask.shape == (2, h, w) and mask.dtype == bool and 0.01 < mask.mean() < 0.2
    left, _ = robot.render_stereo()
    assert left[mask[0]].mean() < left[~mask[0]].mean() - 30                # the dark arm against the light room
    assert (mask[0] != mask[1]).any()                                        # two eyes, two views of it
    with pytest.raises(RuntimeError, match="render=True"):
        PyBulletRobot(render=False).self_mask()
