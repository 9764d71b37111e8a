"""robot_hal.urdf_spec and urdf/mobile_manipulator.urdf: the shipped robot loads everywhere; broken files fail clearly."""
from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pybullet
import pytest
import yourdfpy
from pybullet_utils import bullet_client

from robot_hal.interface import MOTOR_DOF
from robot_hal.urdf_spec import DEFAULT_URDF, HOME_POSE, MOTOR_NAMES, UrdfError, load_robot_spec

TEXT = DEFAULT_URDF.read_text()
EXPECTED_NAMES = tuple(f"r_j{k}" for k in range(1, 8)) + (
    "r_finger_l", "r_finger_r", "base_x", "base_y", "base_yaw", "torso_lift",
)


def test_shipped_urdf_gives_13_dof_in_motor_order_with_positive_limits():
    spec = load_robot_spec()
    assert spec.names == EXPECTED_NAMES == MOTOR_NAMES
    assert len(spec.joints) == MOTOR_DOF
    assert np.all(spec.lower < spec.upper)
    for key in ("max_velocity", "max_acceleration", "max_jerk"):
        assert np.all(getattr(spec, key) > 0), key
    assert all(j.max_effort > 0 for j in spec.joints)
    np.testing.assert_allclose(spec.upper[7:9], 0.04)  # each finger opens 4 cm
    assert spec.stereo_baseline == pytest.approx(0.12)  # measured from the optical frames, not typed twice
    assert (spec.camera_height, spec.camera_width) == (128, 256)  # <msarnn:camera>, stated once in the URDF
    assert np.all((HOME_POSE >= spec.lower) & (HOME_POSE <= spec.upper))
    assert not HOME_POSE.flags.writeable


def test_default_path_lives_in_the_repository():
    assert DEFAULT_URDF.is_file()
    assert DEFAULT_URDF.parent.name == "urdf"


def test_committed_urdf_matches_its_generator():
    spec = importlib.util.spec_from_file_location("generate_robot", DEFAULT_URDF.parent / "generate_robot.py")
    gen = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("generate_robot", gen)  # dataclasses look their module up while building
    spec.loader.exec_module(gen)
    assert gen.build() == TEXT, "urdf/mobile_manipulator.urdf is stale: run urdf/generate_robot.py"


def test_loader_does_not_import_torch():
    code = "import sys, robot_hal.urdf_spec as u; u.load_robot_spec(); assert 'torch' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_yourdfpy_validates_the_shipped_urdf():
    robot = yourdfpy.URDF.load(str(DEFAULT_URDF), build_scene_graph=True, load_meshes=False)
    assert robot.validate(), robot._errors
    assert set(robot.actuated_joint_names) == set(EXPECTED_NAMES)


def test_pybullet_loads_the_shipped_urdf_with_exactly_the_13_actuated_joints():
    c = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
    try:
        body = c.loadURDF(str(DEFAULT_URDF), useFixedBase=True, flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        moving = {}
        for i in range(c.getNumJoints(body)):
            info = c.getJointInfo(body, i)
            if info[2] != pybullet.JOINT_FIXED:
                moving[info[1].decode()] = info[2]
            assert c.getDynamicsInfo(body, i)[0] > 0  # every link has a mass
        assert set(moving) == set(EXPECTED_NAMES)
        assert moving["base_yaw"] == pybullet.JOINT_REVOLUTE and moving["torso_lift"] == pybullet.JOINT_PRISMATIC
    finally:
        c.disconnect()


def test_inertias_are_physical():
    """Every link's inertia is positive definite and obeys the triangle inequality (a real rigid body)."""
    robot = yourdfpy.URDF.load(str(DEFAULT_URDF), build_scene_graph=False, load_meshes=False)
    for link in robot.robot.links:
        assert link.inertial is not None and link.inertial.mass > 0, link.name
        eig = np.linalg.eigvalsh(link.inertial.inertia)
        assert eig.min() > 0, link.name
        assert eig[0] + eig[1] >= eig[2] * (1 - 1e-9), link.name


# ---- broken files: each mutation of the shipped text and the words its error must contain ----------
def _swap(old: str, new: str, count: int = 1):
    def mutate(text: str) -> str:
        assert old in text, old
        return text.replace(old, new, count)
    return mutate


def _in_joint(name: str, pattern: str, repl: str):
    """Replace the first regex match of `pattern` inside the <joint name="name"> element only."""
    def mutate(text: str) -> str:
        start = text.index(f'<joint name="{name}"')
        end = text.index("</joint>", start)
        block, n = re.subn(pattern, repl, text[start:end], count=1)
        assert n == 1, pattern
        return text[:start] + block + text[end:]
    return mutate


def _insert_after_robot(snippet: str):
    def mutate(text: str) -> str:
        head, tail = text.split('">\n', 1)  # end of the <robot ...> start tag
        return f'{head}">\n{snippet}\n{tail}'
    return mutate


BROKEN = {
    "malformed_xml": (_swap("</joint>", "</jiont>"), ["malformed XML", "mismatched tag"]),
    "duplicate_link": (_insert_after_robot('  <link name="r_link3"/>'), ['duplicate link name "r_link3"']),
    "duplicate_joint": (
        _insert_after_robot('  <joint name="r_j4" type="fixed"><parent link="odom"/><child link="extra"/></joint>'
                            '\n  <link name="extra"/>'),
        ['duplicate joint name "r_j4"'],
    ),
    "unknown_link": (_swap('<child link="r_link5"/>', '<child link="r_link_5"/>'),
                     ['<joint name="r_j5">', 'unknown child link "r_link_5"']),
    "missing_limit": (_in_joint("r_j3", r"<limit [^>]*/>", ""), ['<joint name="r_j3"> is actuated but has no <limit>']),
    "missing_motion_limits": (_in_joint("r_j6", r"<msarnn:motion_limits [^>]*/>", ""),
                              ['<joint name="r_j6"> needs exactly one <msarnn:motion_limits']),
    "two_roots": (_insert_after_robot('  <link name="floating_thing"/>'), ["exactly one root", "floating_thing"]),
    "missing_required_joint": (_swap('name="base_yaw"', 'name="base_theta"'), ['required joint "base_yaw"']),
    "wrong_joint_type": (_swap('<joint name="torso_lift" type="prismatic">', '<joint name="torso_lift" type="revolute">'),
                         ['<joint name="torso_lift"> has type \'revolute\', expected \'prismatic\'']),
    "bad_number": (_swap('velocity="1.39"', 'velocity="fast"'), ['<joint name="r_j1"> <limit>', "velocity='fast'"]),
    "non_positive_jerk": (_in_joint("r_finger_l", r'max_jerk="[^"]*"', 'max_jerk="0"'), ['<joint name="r_finger_l">', "max_jerk='0'", "> 0"]),
    "two_parents": (
        _insert_after_robot('  <joint name="glue" type="fixed"><parent link="odom"/><child link="r_tcp"/></joint>'),
        ['link "r_tcp" already has parent joint'],
    ),
    "missing_camera": (_swap('<msarnn:camera width="256" height="128"/>', ''), ["needs exactly one <msarnn:camera", "found 0"]),
    "fractional_camera": (_swap('<msarnn:camera width="256"', '<msarnn:camera width="25.6"'),
                          ["<msarnn:camera> attribute width='25.6' must be a whole number of pixels"]),
    "inverted_range": (_swap('lower="0" upper="0.3"', 'lower="0.3" upper="0"'),
                       ['<joint name="torso_lift"> <limit> needs lower < upper']),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_broken_urdf_gives_a_clear_error(tmp_path: Path, case: str):
    mutate, words = BROKEN[case]
    broken = mutate(TEXT)
    assert broken != TEXT
    path = tmp_path / f"{case}.urdf"
    path.write_text(broken)
    with pytest.raises(UrdfError) as err:
        load_robot_spec(path)
    message = str(err.value)
    assert message.startswith(str(path)), message
    for w in words:
        assert w in message, f"{w!r} not in {message!r}"


def test_errors_carry_the_line_of_the_element(tmp_path: Path):
    text = _swap('<child link="r_link5"/>', '<child link="nowhere"/>')(TEXT)
    line = next(i for i, s in enumerate(text.splitlines(), 1) if 'link="nowhere"' in s)
    path = tmp_path / "r.urdf"
    path.write_text(text)
    with pytest.raises(UrdfError, match=rf"r\.urdf:{line}: "):
        load_robot_spec(path)


def test_missing_file_is_a_urdf_error(tmp_path: Path):
    with pytest.raises(UrdfError, match="cannot read"):
        load_robot_spec(tmp_path / "nope.urdf")
