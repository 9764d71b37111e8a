"""Strict URDF loader: the robot's 13 actuated DoF, their limits and its camera facts, from one file.

    spec = load_robot_spec()                 # urdf/mobile_manipulator.urdf
    spec.names                               # ('r_j1', ..., 'r_j7', 'r_finger_l', 'r_finger_r',
                                             #  'base_x', 'base_y', 'base_yaw', 'torso_lift')
    spec.lower, spec.upper, spec.max_velocity, spec.max_acceleration, spec.max_jerk   # (13,) each

Units are SI: rad or m, per s, s², s³; effort N·m or N.

Acceleration and jerk limits are not part of standard URDF. Each actuated joint carries them in a
namespaced child element, next to its standard `<limit>`:

    <robot name="..." xmlns:msarnn="urn:stereo-msarnn:urdf:1">
      <joint name="r_j1" type="revolute"> ...
        <limit lower="-1.2" upper="3.0" velocity="1.39" effort="39"/>
        <msarnn:motion_limits max_acceleration="5.0" max_jerk="50.0"/>

The camera's image size (each eye, pixels) is stated once, in the URDF, by one namespaced element in
a link (the camera body); every image size in the project comes from it through `RobotSpec`:

    <msarnn:camera width="256" height="128"/>

PyBullet and yourdfpy ignore these elements silently; pytorch-kinematics' parser prints "Unknown tag"
for it, so `sim.kinematics` strips namespaced elements before handing the text over.

This loader is strict where yourdfpy is forgiving (it recovers from malformed XML and misses
duplicate link names): malformed XML, duplicate link or joint names, joints naming unknown links,
a link with two parents, a kinematic graph that is not a tree with exactly one root, a missing
or wrong-typed required joint, missing or invalid `<limit>` / `<msarnn:motion_limits>`, each raise
`UrdfError` naming the file and the element (and the line where it is known). It parses with the
standard library only (no torch, no pybullet).
"""
from __future__ import annotations

import math
import xml.parsers.expat
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from robot_hal.interface import MOTOR_DOF, JointLimits, RobotSpec

DEFAULT_URDF = Path(__file__).resolve().parents[1] / "urdf" / "mobile_manipulator.urdf"
MSARNN_NS = "urn:stereo-msarnn:urdf:1"
MOTION_LIMITS_TAG = f"{{{MSARNN_NS}}}motion_limits"
CAMERA_TAG = f"{{{MSARNN_NS}}}camera"

#: The 13 actuated joints in motor-vector order (robot_hal.interface) and the URDF type each must have.
MOTOR_JOINTS: tuple[tuple[str, str], ...] = (
    *((f"r_j{k}", "revolute") for k in range(1, 8)),
    ("r_finger_l", "prismatic"),
    ("r_finger_r", "prismatic"),
    ("base_x", "prismatic"),
    ("base_y", "prismatic"),
    ("base_yaw", "revolute"),
    ("torso_lift", "prismatic"),
)
MOTOR_NAMES: tuple[str, ...] = tuple(n for n, _ in MOTOR_JOINTS)
CAMERA_LINKS = ("cam_left_optical", "cam_right_optical")
TCP_LINK = "r_tcp"

#: Home (13,), motor order: right arm folded in front of the torso, the open gripper pointing 45°
#: forward-down about 0.45 m ahead of the base centre and 0.97 m high (25 cm above a 0.72 m table,
#: in view of both eyes), base at the odometry origin, torso lift at 0.15 m.
HOME_POSE = np.array([0.5, 0.15, 0.0, 2.2, 0.0, -1.9, 0.0, 0.04, 0.04, 0.0, 0.0, 0.0, 0.15], dtype=np.float64)
HOME_POSE.setflags(write=False)

_ACTUATED = ("revolute", "prismatic", "continuous")
_JOINT_TYPES = ("fixed", "revolute", "prismatic", "continuous", "floating", "planar")


class UrdfError(ValueError):
    """The URDF is malformed or misses what the project needs. The message names the file and element."""


def _parse(path: Path) -> tuple[ET.Element, dict[int, int]]:
    """Parse XML strictly with expat; returns the root and {id(element): line number}."""
    try:
        data = path.read_bytes()
    except OSError as e:
        raise UrdfError(f"{path}: cannot read URDF ({e.strerror})") from e
    lines: dict[int, int] = {}
    stack: list[ET.Element] = []
    root: list[ET.Element] = []
    parser = xml.parsers.expat.ParserCreate(namespace_separator=" ")

    def start(tag: str, attrs: dict[str, str]) -> None:
        if " " in tag:  # "uri local" -> ElementTree's "{uri}local"
            uri, local = tag.split(" ", 1)
            tag = f"{{{uri}}}{local}"
        el = ET.Element(tag, attrs) if not stack else ET.SubElement(stack[-1], tag, attrs)
        lines[id(el)] = parser.CurrentLineNumber
        if not stack:
            root.append(el)
        stack.append(el)

    parser.StartElementHandler = start
    parser.EndElementHandler = lambda tag: stack.pop()
    try:
        parser.Parse(data, True)
    except xml.parsers.expat.ExpatError as e:
        raise UrdfError(f"{path}:{e.lineno}:{e.offset}: malformed XML: {xml.parsers.expat.ErrorString(e.code)}") from e
    return root[0], lines


class _Checker:
    def __init__(self, path: Path, lines: dict[int, int]) -> None:
        self.path, self.lines = path, lines

    def fail(self, el: ET.Element | None, message: str) -> UrdfError:
        where = f"{self.path}:{self.lines[id(el)]}" if el is not None and id(el) in self.lines else str(self.path)
        return UrdfError(f"{where}: {message}")

    def float_attr(self, el: ET.Element, what: str, attr: str, positive: bool = False) -> float:
        raw = el.get(attr)
        if raw is None:
            raise self.fail(el, f"{what} misses attribute {attr!r}")
        try:
            value = float(raw)
        except ValueError:
            raise self.fail(el, f"{what} attribute {attr}={raw!r} is not a number") from None
        if not math.isfinite(value) or (positive and value <= 0):
            raise self.fail(el, f"{what} attribute {attr}={raw!r} must be {'> 0' if positive else 'finite'}")
        return value


def _check_tree(ck: _Checker, robot: ET.Element) -> dict[str, ET.Element]:
    """Check names, references and tree shape; return {joint name: <joint>}."""
    links: dict[str, ET.Element] = {}
    for el in robot.findall("link"):
        name = el.get("name")
        if not name:
            raise ck.fail(el, "<link> has no name")
        if name in links:
            raise ck.fail(el, f'duplicate link name "{name}" (first defined at line {ck.lines.get(id(links[name]))})')
        links[name] = el
    joints: dict[str, ET.Element] = {}
    parent_of: dict[str, str] = {}
    children: dict[str, list[str]] = {n: [] for n in links}
    for el in robot.findall("joint"):
        name = el.get("name")
        what = f'<joint name="{name}">'
        if not name:
            raise ck.fail(el, "<joint> has no name")
        if name in joints:
            raise ck.fail(el, f'duplicate joint name "{name}" (first defined at line {ck.lines.get(id(joints[name]))})')
        joints[name] = el
        if el.get("type") not in _JOINT_TYPES:
            raise ck.fail(el, f"{what} has type {el.get('type')!r}; allowed {list(_JOINT_TYPES)}")
        ends = {}
        for role in ("parent", "child"):
            sub = el.find(role)
            link = sub.get("link") if sub is not None else None
            if not link:
                raise ck.fail(el, f"{what} misses <{role} link=...>")
            if link not in links:
                raise ck.fail(sub, f'{what} names unknown {role} link "{link}"')
            ends[role] = link
        child = ends["child"]
        if child in parent_of:
            raise ck.fail(el, f'{what}: link "{child}" already has parent joint "{parent_of[child]}"')
        parent_of[child] = name
        children[ends["parent"]].append(child)
    roots = [n for n in links if n not in parent_of]
    if len(roots) != 1:
        raise ck.fail(robot, f"the links must form one tree with exactly one root; roots found: {roots or 'none (a cycle)'}")
    seen, todo = set(), [roots[0]]
    while todo:
        n = todo.pop()
        seen.add(n)
        todo.extend(children[n])
    if len(seen) != len(links):
        raise ck.fail(robot, f"links not reachable from root {roots[0]!r} (a cycle): {sorted(set(links) - seen)}")
    return joints


def _joint_limits(ck: _Checker, el: ET.Element) -> JointLimits:
    name = el.get("name")
    what = f'<joint name="{name}">'
    limit = el.find("limit")
    if limit is None:
        raise ck.fail(el, f"{what} is actuated but has no <limit>")
    lower = ck.float_attr(limit, f"{what} <limit>", "lower")
    upper = ck.float_attr(limit, f"{what} <limit>", "upper")
    if not lower < upper:
        raise ck.fail(limit, f"{what} <limit> needs lower < upper, got lower={lower}, upper={upper}")
    velocity = ck.float_attr(limit, f"{what} <limit>", "velocity", positive=True)
    effort = ck.float_attr(limit, f"{what} <limit>", "effort", positive=True)
    dyn = el.findall(MOTION_LIMITS_TAG)
    if len(dyn) != 1:
        raise ck.fail(
            el, f"{what} needs exactly one <msarnn:motion_limits max_acceleration=... max_jerk=...> "
            f'(xmlns:msarnn="{MSARNN_NS}"), found {len(dyn)}'
        )
    acc = ck.float_attr(dyn[0], f"{what} <msarnn:motion_limits>", "max_acceleration", positive=True)
    jerk = ck.float_attr(dyn[0], f"{what} <msarnn:motion_limits>", "max_jerk", positive=True)
    return JointLimits(name, lower, upper, velocity, acc, jerk, effort)


def _stereo_baseline(ck: _Checker, robot: ET.Element, joints: dict[str, ET.Element]) -> float:
    """Distance between the optical frames, which must hang by fixed joints off one common link."""
    by_child = {j.find("child").get("link"): j for j in joints.values()}
    found = []
    for link in CAMERA_LINKS:
        j = by_child.get(link)
        if j is None or j.get("type") != "fixed":
            raise ck.fail(robot, f'camera link "{link}" must be the child of a fixed joint')
        origin = j.find("origin")
        xyz = (origin.get("xyz") if origin is not None else None) or "0 0 0"
        try:
            vec = np.array([float(v) for v in xyz.split()], dtype=np.float64)
        except ValueError:
            raise ck.fail(origin, f'<joint name="{j.get("name")}"> <origin xyz={xyz!r}> is not three numbers') from None
        if vec.shape != (3,):
            raise ck.fail(origin, f'<joint name="{j.get("name")}"> <origin xyz={xyz!r}> is not three numbers')
        found.append((j.find("parent").get("link"), vec))
    if found[0][0] != found[1][0]:
        raise ck.fail(robot, f"{CAMERA_LINKS} must share one parent link, got {found[0][0]!r} and {found[1][0]!r}")
    return float(np.linalg.norm(found[0][1] - found[1][1]))


def _camera_size(ck: _Checker, robot: ET.Element) -> tuple[int, int]:
    """(width, height) [px] from the one <msarnn:camera width=... height=...> of the robot."""
    found = robot.findall(f"link/{CAMERA_TAG}")
    if len(found) != 1:
        raise ck.fail(robot, f'needs exactly one <msarnn:camera width="..." height="..."/> in a link (each eye\'s image '
                             f'size in pixels; xmlns:msarnn="{MSARNN_NS}"), found {len(found)}')
    size = []
    for attr in ("width", "height"):
        value = ck.float_attr(found[0], "<msarnn:camera>", attr, positive=True)
        if value != int(value):
            raise ck.fail(found[0], f"<msarnn:camera> attribute {attr}={found[0].get(attr)!r} must be a whole number of pixels")
        size.append(int(value))
    return size[0], size[1]


def load_robot_spec(path: str | Path = DEFAULT_URDF) -> RobotSpec:
    """Parse and check `path`; return the 13 DoF in motor order with their limits. Raises UrdfError."""
    path = Path(path)
    robot, lines = _parse(path)
    ck = _Checker(path, lines)
    if robot.tag != "robot":
        raise ck.fail(robot, f"root element is <{robot.tag}>, expected <robot>")
    joints = _check_tree(ck, robot)
    limits = []
    for name, kind in MOTOR_JOINTS:
        el = joints.get(name)
        if el is None:
            raise ck.fail(robot, f'required joint "{name}" (type {kind}) is missing; the motor order needs {list(MOTOR_NAMES)}')
        if el.get("type") != kind:
            raise ck.fail(el, f'<joint name="{name}"> has type {el.get("type")!r}, expected {kind!r}')
        limits.append(_joint_limits(ck, el))
    for name, el in joints.items():  # every other actuated joint must be just as well specified
        if name not in MOTOR_NAMES and el.get("type") in _ACTUATED:
            _joint_limits(ck, el)
    link_names = {el.get("name") for el in robot.findall("link")}
    for link in (TCP_LINK, *CAMERA_LINKS):
        if link not in link_names:
            raise ck.fail(robot, f'required link "{link}" is missing')
    width, height = _camera_size(ck, robot)
    spec = RobotSpec(joints=tuple(limits), camera_width=width, camera_height=height,
                     stereo_baseline=_stereo_baseline(ck, robot, joints))
    assert len(spec.joints) == MOTOR_DOF
    home_ok = (HOME_POSE >= spec.lower) & (HOME_POSE <= spec.upper)
    if not home_ok.all():
        bad = [spec.names[i] for i in np.flatnonzero(~home_ok)]
        raise ck.fail(robot, f"HOME_POSE lies outside the joint limits for {bad}")
    return spec
