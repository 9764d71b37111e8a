#!/usr/bin/env python3
"""Write `urdf/mobile_manipulator.urdf`, the twin's robot, from the dimensions in this file.

    .venv/bin/python urdf/generate_robot.py            # rewrites urdf/mobile_manipulator.urdf
    .venv/bin/python urdf/generate_robot.py --check    # exit 1 if the committed file is stale

The committed .urdf is what everything loads; this script only keeps the numbers in one place and
computes every inertia from the primitive shapes (box, cylinder, sphere) it is made of.

The robot (paper, section IV): an omnidirectional base (three steered wheels, drawn only) driven
through virtual joints `base_x`, `base_y`, `base_yaw` from the fixed root `odom`; a torso on a
prismatic lift `torso_lift`; a 7-DoF right arm `r_j1..r_j7` (alternating pitch/roll axes like a
Kinova Gen3, anthropomorphic: shoulder flexion, abduction, humeral roll, elbow, forearm roll, wrist
pitch, wrist roll) with a parallel gripper `r_finger_l`, `r_finger_r` and a TCP frame `r_tcp`
between the pads; a static, tucked left arm (fixed joints); a head with a ZED-like stereo camera
at a fixed downward tilt (`cam_left_optical`, `cam_right_optical`: z forward, x right, y down).

Units: metres, radians, kilograms, seconds. At zero joint angles the right arm hangs straight
down; every arm link's z axis points along the arm towards the hand. Reach from the shoulder (j2)
to the TCP: 0.38 + 0.32 + 0.07 + 0.121 = 0.89 m; the shoulder is 0.99 m + lift above the floor.
"""
from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent / "mobile_manipulator.urdf"
NS = "urn:stereo-msarnn:urdf:1"  # namespace of <msarnn:motion_limits>; see robot_hal/urdf_spec.py
PI = math.pi

# ---- dimensions [m] -------------------------------------------------------------------------
CHASSIS_R, CHASSIS_H, CHASSIS_Z0 = 0.28, 0.22, 0.05  # chassis cylinder, its bottom above the floor
WHEEL_R, WHEEL_W, WHEEL_RING = 0.05, 0.035, 0.19  # three steered wheels on a ring (drawn only)
LIFT_XYZ = (-0.04, 0.0, 0.27)  # torso_lift origin in base_link (torso frame at lift 0)
TORSO = (0.20, 0.30, 0.80)  # torso column box (x, y, z), from z = 0 up in the torso frame
MAST = (0.12, 0.16, 0.60)  # mast box in base_link, hidden in the torso until it lifts
NECK_R, NECK_H = 0.04, 0.16
HEAD = (0.14, 0.22, 0.12)  # head box, centred NECK_H + HEAD_z/2 above the torso top
ZED = (0.033, 0.175, 0.030)  # ZED-like camera body
CAM_TILT = math.radians(40.0)  # fixed downward pitch of the camera
BASELINE = 0.12  # stereo baseline between the two optical centres
CAMERA_IMAGE = (256, 128)  # (width, height) of each eye's image [px]: the one place the camera size is stated
LENS_DEPTH = 0.004  # the lens cylinders stand this far out of the camera body
# The optical centre sits this far in front of the lens: every triangle of the camera's own body must
# lie clearly behind the eye, or TinyRenderer mis-clips one that reaches the eye plane and whole
# frames come out black (seen at 1 pose in 150 of an expert episode with the eye on the lens face).
EYE_CLEARANCE = 0.005
SHOULDER_XYZ = (0.04, 0.15, 0.72)  # shoulder mounts in the torso frame (y mirrored for the left arm)
SHOULDER_W = 0.08  # j1 -> j2, outward
UPPER_A, UPPER_B = 0.19, 0.19  # j2 -> j3 -> j4 (upper arm 0.38)
FORE_A, FORE_B = 0.16, 0.16  # j4 -> j5 -> j6 (forearm 0.32)
WRIST = 0.07  # j6 -> j7
ARM_R = (0.050, 0.045, 0.045, 0.040, 0.040, 0.035, 0.035)  # link radii
FLANGE_H, PALM = 0.03, (0.06, 0.12, 0.05)  # palm box below a flange cylinder
FINGER = (0.020, 0.010, 0.065)  # finger body box (x, thickness, length)
PAD = (0.018, 0.004, 0.042)  # rubber pad box on the inner face
FINGER_OPEN = 0.04  # max opening of each finger from the centre line
TCP_Z = FLANGE_H + PALM[2] + 0.041  # TCP: centre between the pads, in r_link7

# ---- joint limits: (lower, upper, velocity, effort, max_acceleration, max_jerk) ---------------
# Jerk limits let the servo reach its acceleration limit in a/j = 20 ms (arm) to 50 ms (base, torso):
# well inside one 100 ms control period, so 10 Hz targets are tracked without lag (with a jerk of 50
# rad/s^3 the arm lagged ~0.1 rad on a ramp at 30% of the step limit).
BIG = (1.39, 39.0, 8.0, 400.0)  # Kinova-Gen3-like large actuator: rad/s, N m, rad/s^2, rad/s^3
SMALL = (1.22, 9.0, 8.0, 400.0)
ARM_LIMITS = {
    "r_j1": (-1.2, 3.0, *BIG),  # shoulder flexion (+ raises the arm forward)
    "r_j2": (-1.8, 1.2, *BIG),  # shoulder abduction (+ towards the body)
    "r_j3": (-2.6, 2.6, *BIG),  # humeral roll
    "r_j4": (0.0, 2.6, *BIG),  # elbow flexion
    "r_j5": (-2.6, 2.6, *SMALL),  # forearm roll
    "r_j6": (-2.4, 2.4, *SMALL),  # wrist pitch
    "r_j7": (-2.9, 2.9, *SMALL),  # wrist roll
}
FINGER_LIMITS = (0.0, FINGER_OPEN, 0.06, 60.0, 1.0, 20.0)  # m, m/s, N, m/s^2, m/s^3
BASE_LIMITS = {
    "base_x": (-5.0, 5.0, 0.6, 2000.0, 1.0, 20.0),
    "base_y": (-5.0, 5.0, 0.6, 2000.0, 1.0, 20.0),
    "base_yaw": (-PI, PI, 1.0, 600.0, 2.0, 40.0),
    "torso_lift": (0.0, 0.30, 0.08, 1500.0, 0.3, 6.0),
}
# The static left arm's pose (rad): tucked beside the torso, hand above table height.
LEFT_POSE = (-0.3, 0.15, 0.0, 2.4, 0.0, 1.2, 0.0)
LEFT_FINGER = 0.01

# ---- materials (rgba) ------------------------------------------------------------------------
MATERIALS = {
    "base_grey": (0.25, 0.26, 0.28, 1.0),
    "rubber": (0.05, 0.05, 0.05, 1.0),
    "torso_white": (0.88, 0.88, 0.85, 1.0),
    "mast_silver": (0.65, 0.66, 0.68, 1.0),
    "arm_dark": (0.18, 0.19, 0.21, 1.0),
    "arm_silver": (0.72, 0.73, 0.75, 1.0),
    "gripper_dark": (0.12, 0.12, 0.13, 1.0),
    "pad_orange": (0.95, 0.45, 0.10, 1.0),
    "zed_black": (0.08, 0.08, 0.09, 1.0),
    "lens_blue": (0.10, 0.15, 0.35, 1.0),
}


# ---- primitives and their inertia ------------------------------------------------------------
def rpy_matrix(rpy: tuple[float, float, float]) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cx, sx, cy, sy, cz, sz = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


@dataclass
class Part:
    """One primitive of a link: kind 'box' (size x y z), 'cylinder' (radius, length along its z) or 'sphere'."""

    kind: str
    dims: tuple[float, ...]
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mass: float = 0.0
    material: str = "arm_dark"
    collide: bool = True
    visible: bool = True

    def inertia_about_centre(self) -> np.ndarray:
        m = self.mass
        if self.kind == "box":
            x, y, z = self.dims
            diag = (m / 12 * (y * y + z * z), m / 12 * (x * x + z * z), m / 12 * (x * x + y * y))
        elif self.kind == "cylinder":
            r, h = self.dims
            side = m * (3 * r * r + h * h) / 12
            diag = (side, side, m * r * r / 2)
        elif self.kind == "sphere":
            (r,) = self.dims
            diag = (2 / 5 * m * r * r,) * 3
        else:
            raise ValueError(f"unknown primitive {self.kind!r}")
        rot = rpy_matrix(self.rpy)
        return rot @ np.diag(diag) @ rot.T

    def geometry_xml(self) -> str:
        if self.kind == "box":
            return f'<box size="{_f(self.dims[0])} {_f(self.dims[1])} {_f(self.dims[2])}"/>'
        if self.kind == "cylinder":
            return f'<cylinder radius="{_f(self.dims[0])}" length="{_f(self.dims[1])}"/>'
        return f'<sphere radius="{_f(self.dims[0])}"/>'


@dataclass
class Link:
    name: str
    parts: list[Part] = field(default_factory=list)
    #: links without a body (virtual base joints, frames) get a nominal 10 g, 1 cm sphere so every
    #: simulator treats them as bodies with a well-defined, tiny inertia
    nominal_mass: float = 0.01
    #: extra child elements written as they are (the camera's <msarnn:camera>)
    extra: list[str] = field(default_factory=list)

    def inertial(self) -> tuple[float, np.ndarray, np.ndarray]:
        """(mass, centre of mass (3,), inertia (3, 3) about the centre of mass, link axes)."""
        massive = [p for p in self.parts if p.mass > 0]
        if not massive:
            point = Part("sphere", (0.01,), mass=self.nominal_mass)
            return point.mass, np.zeros(3), point.inertia_about_centre()
        mass = sum(p.mass for p in massive)
        com = sum(p.mass * np.asarray(p.xyz) for p in massive) / mass
        inertia = np.zeros((3, 3))
        for p in massive:  # parallel-axis theorem about the common centre of mass
            d = np.asarray(p.xyz) - com
            inertia += p.inertia_about_centre() + p.mass * (d @ d * np.eye(3) - np.outer(d, d))
        return mass, com, inertia


@dataclass
class Joint:
    name: str
    kind: str  # fixed | revolute | prismatic
    parent: str
    child: str
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    limits: tuple[float, ...] | None = None  # (lower, upper, velocity, effort, max_acc, max_jerk)


def _f(x: float) -> str:
    s = f"{x:.9g}"
    return "0" if s == "-0" else s


def _v(v) -> str:
    return " ".join(_f(float(x)) for x in v)


def link_xml(link: Link) -> str:
    mass, com, inertia = link.inertial()
    out = [f'  <link name="{link.name}">']
    out.append(f'    <inertial><origin xyz="{_v(com)}" rpy="0 0 0"/><mass value="{_f(mass)}"/>')
    i = np.where(np.abs(inertia) < 1e-12, 0.0, inertia)
    out.append(
        f'      <inertia ixx="{i[0, 0]:.6e}" ixy="{i[0, 1]:.6e}" ixz="{i[0, 2]:.6e}" '
        f'iyy="{i[1, 1]:.6e}" iyz="{i[1, 2]:.6e}" izz="{i[2, 2]:.6e}"/></inertial>'
    )
    for p in link.parts:
        origin = f'<origin xyz="{_v(p.xyz)}" rpy="{_v(p.rpy)}"/>'
        if p.visible:
            out.append(
                f"    <visual>{origin}<geometry>{p.geometry_xml()}</geometry>"
                f'<material name="{p.material}"/></visual>'
            )
        if p.collide:
            out.append(f"    <collision>{origin}<geometry>{p.geometry_xml()}</geometry></collision>")
    out += [f"    {e}" for e in link.extra]
    out.append("  </link>")
    return "\n".join(out)


def joint_xml(j: Joint) -> str:
    out = [f'  <joint name="{j.name}" type="{j.kind}">']
    out.append(f'    <parent link="{j.parent}"/><child link="{j.child}"/>')
    out.append(f'    <origin xyz="{_v(j.xyz)}" rpy="{_v(j.rpy)}"/>')
    if j.kind != "fixed":
        lo, hi, vel, eff, acc, jerk = j.limits
        out.append(f'    <axis xyz="{_v(j.axis)}"/>')
        out.append(f'    <limit lower="{_f(lo)}" upper="{_f(hi)}" velocity="{_f(vel)}" effort="{_f(eff)}"/>')
        out.append(f'    <msarnn:motion_limits max_acceleration="{_f(acc)}" max_jerk="{_f(jerk)}"/>')
    out.append("  </joint>")
    return "\n".join(out)


# ---- the robot -------------------------------------------------------------------------------
def cyl_z(r, h, z0, mass, material, **kw) -> Part:
    """A cylinder along the link's z axis from z0 to z0 + h."""
    return Part("cylinder", (r, h), (0.0, 0.0, z0 + h / 2), mass=mass, material=material, **kw)


def build_base(links: list[Link], joints: list[Joint]) -> None:
    links += [Link("odom"), Link("base_x_link"), Link("base_y_link")]
    joints.append(Joint("base_x", "prismatic", "odom", "base_x_link", axis=(1, 0, 0), limits=BASE_LIMITS["base_x"]))
    joints.append(Joint("base_y", "prismatic", "base_x_link", "base_y_link", axis=(0, 1, 0), limits=BASE_LIMITS["base_y"]))
    chassis = cyl_z(CHASSIS_R, CHASSIS_H, CHASSIS_Z0, 38.0, "base_grey")
    bumper = Part("box", (0.06, 0.20, 0.05), (CHASSIS_R - 0.01, 0, CHASSIS_Z0 + 0.06), mass=0.5, material="rubber")
    mast = Part("box", MAST, (LIFT_XYZ[0], 0, LIFT_XYZ[2] + MAST[2] / 2), mass=4.0, material="mast_silver")
    links.append(Link("base_link", [chassis, bumper, mast]))
    joints.append(Joint("base_yaw", "revolute", "base_y_link", "base_link", axis=(0, 0, 1), limits=BASE_LIMITS["base_yaw"]))
    for k in range(3):  # three steered wheels (drawn, no collision: the base moves by its virtual joints)
        a = 2 * PI * k / 3
        hub = Part("cylinder", (0.025, 0.05), (0, 0, WHEEL_R + 0.025), mass=0.3, material="mast_silver", collide=False)
        tyre = Part("cylinder", (WHEEL_R, WHEEL_W), (0, 0, WHEEL_R), (PI / 2, 0, 0), mass=0.8, material="rubber", collide=False)
        links.append(Link(f"wheel_{k + 1}", [hub, tyre]))
        joints.append(Joint(f"wheel_{k + 1}_joint", "fixed", "base_link", f"wheel_{k + 1}",
                            xyz=(WHEEL_RING * math.cos(a), WHEEL_RING * math.sin(a), 0.0), rpy=(0, 0, a)))


def build_torso_and_head(links: list[Link], joints: list[Joint]) -> None:
    column = Part("box", TORSO, (0, 0, TORSO[2] / 2), mass=18.0, material="torso_white")
    links.append(Link("torso_link", [column]))
    joints.append(Joint("torso_lift", "prismatic", "base_link", "torso_link", xyz=LIFT_XYZ, axis=(0, 0, 1),
                        limits=BASE_LIMITS["torso_lift"]))
    neck = cyl_z(NECK_R, NECK_H, 0.0, 0.6, "mast_silver")
    head = Part("box", HEAD, (0, 0, NECK_H + HEAD[2] / 2), mass=1.5, material="torso_white")
    links.append(Link("head_link", [neck, head]))
    joints.append(Joint("head_joint", "fixed", "torso_link", "head_link", xyz=(0, 0, TORSO[2])))
    body = Part("box", ZED, (0, 0, 0), mass=0.16, material="zed_black")
    lenses = [Part("cylinder", (0.011, LENS_DEPTH), (ZED[0] / 2 + LENS_DEPTH / 2, s * BASELINE / 2, 0), (0, PI / 2, 0),
                   mass=0.002, material="lens_blue", collide=False) for s in (1, -1)]
    image = f'<msarnn:camera width="{CAMERA_IMAGE[0]}" height="{CAMERA_IMAGE[1]}"/>'
    links.append(Link("zed_camera", [body, *lenses], extra=[image]))
    cam_x = HEAD[0] / 2 + ZED[0] / 2
    joints.append(Joint("zed_joint", "fixed", "head_link", "zed_camera", xyz=(cam_x, 0, NECK_H + HEAD[2] / 2),
                        rpy=(0, CAM_TILT, 0)))
    optical = (-PI / 2, 0, -PI / 2)  # camera (x fwd, y left, z up) -> optical (z fwd, x right, y down)
    for side, s in (("left", 1), ("right", -1)):
        links.append(Link(f"cam_{side}_optical"))
        joints.append(Joint(f"cam_{side}_optical_joint", "fixed", "zed_camera", f"cam_{side}_optical",
                            xyz=(ZED[0] / 2 + LENS_DEPTH + EYE_CLEARANCE, s * BASELINE / 2, 0), rpy=optical))


def arm_links(p: str) -> list[Link]:
    """Links of one arm with prefix p ('r_' or 'l_'); frames with z along the arm, y outward at zero."""
    r = ARM_R
    housing = Part("cylinder", (r[0], SHOULDER_W + r[0]), (0, (SHOULDER_W - r[0]) / 2, 0), (PI / 2, 0, 0),
                   mass=1.2, material="arm_dark")
    ring = lambda rad, z, m: Part("cylinder", (rad * 1.08, 0.02), (0, 0, z), mass=m, material="arm_silver")  # noqa: E731
    return [
        Link(f"{p}shoulder_mount", [Part("cylinder", (0.06, 0.02), (0, 0.01, 0), (PI / 2, 0, 0), mass=0.3, material="arm_silver")]),
        Link(f"{p}link1", [housing]),
        Link(f"{p}link2", [cyl_z(r[1], UPPER_A, 0.0, 1.0, "arm_dark"), ring(r[1], UPPER_A, 0.1)]),
        Link(f"{p}link3", [cyl_z(r[2], UPPER_B, 0.0, 1.0, "arm_dark"),
                           Part("sphere", (r[2] * 1.05,), (0, 0, UPPER_B), mass=0.2, material="arm_silver")]),
        Link(f"{p}link4", [cyl_z(r[3], FORE_A, 0.0, 0.8, "arm_dark"), ring(r[3], FORE_A, 0.08)]),
        Link(f"{p}link5", [cyl_z(r[4], FORE_B, 0.0, 0.7, "arm_dark"),
                           Part("sphere", (r[4] * 1.05,), (0, 0, FORE_B), mass=0.15, material="arm_silver")]),
        Link(f"{p}link6", [cyl_z(r[5], WRIST, 0.0, 0.5, "arm_dark"), ring(r[5], WRIST, 0.05)]),
        Link(f"{p}link7", [cyl_z(0.04, FLANGE_H, 0.0, 0.2, "arm_silver"),
                           Part("box", PALM, (0, 0, FLANGE_H + PALM[2] / 2), mass=0.7, material="gripper_dark")]),
    ]


def finger_link(name: str, s: int) -> Link:
    """A finger whose pad's inner face lies on the joint's y = 0 plane (s = +1 left, -1 right)."""
    body = Part("box", FINGER, (0, s * (PAD[1] + FINGER[1] / 2), FINGER[2] / 2), mass=0.05, material="gripper_dark")
    pad = Part("box", PAD, (0, s * PAD[1] / 2, FINGER[2] - PAD[2] / 2), mass=0.005, material="pad_orange")
    return Link(name, [body, pad])


def build_arm(links: list[Link], joints: list[Joint], side: str) -> None:
    p = side[0] + "_"
    right = side == "right"
    sy = -1.0 if right else 1.0
    links += arm_links(p)
    mount_rpy = (PI, 0, 0) if right else (PI, 0, PI)  # z down and y outward on both sides
    x, y, z = SHOULDER_XYZ
    joints.append(Joint(f"{p}shoulder_mount_joint", "fixed", "torso_link", f"{p}shoulder_mount", xyz=(x, sy * y, z), rpy=mount_rpy))
    chain = [  # (parent, child, origin xyz, axis)
        (f"{p}shoulder_mount", f"{p}link1", (0, 0, 0), (0, 1, 0)),
        (f"{p}link1", f"{p}link2", (0, SHOULDER_W, 0), (1, 0, 0)),
        (f"{p}link2", f"{p}link3", (0, 0, UPPER_A), (0, 0, 1)),
        (f"{p}link3", f"{p}link4", (0, 0, UPPER_B), (0, 1, 0)),
        (f"{p}link4", f"{p}link5", (0, 0, FORE_A), (0, 0, 1)),
        (f"{p}link5", f"{p}link6", (0, 0, FORE_B), (0, 1, 0)),
        (f"{p}link6", f"{p}link7", (0, 0, WRIST), (0, 0, 1)),
    ]
    for k, (parent, child, xyz, axis) in enumerate(chain):
        name = f"{p}j{k + 1}"
        if right:
            joints.append(Joint(name, "revolute", parent, child, xyz=xyz, axis=axis, limits=ARM_LIMITS[name]))
        else:  # mirrored pose baked into fixed joints: rotations about the in-plane x axis keep their sign
            q = LEFT_POSE[k] * (1.0 if axis == (1, 0, 0) else -1.0)
            joints.append(Joint(name, "fixed", parent, child, xyz=xyz, rpy=tuple(q * a for a in axis)))
    palm_z = FLANGE_H + PALM[2]
    for s, finger in ((1, "finger_l"), (-1, "finger_r")):
        links.append(finger_link(f"{p}{finger}_link", s))
        if right:
            joints.append(Joint(f"{p}{finger}", "prismatic", f"{p}link7", f"{p}{finger}_link", xyz=(0, 0, palm_z),
                                axis=(0, s, 0), limits=FINGER_LIMITS))
        else:
            joints.append(Joint(f"{p}{finger}", "fixed", f"{p}link7", f"{p}{finger}_link", xyz=(0, s * LEFT_FINGER, palm_z)))
    if right:
        links.append(Link(f"{p}tcp"))
        joints.append(Joint(f"{p}tcp_joint", "fixed", f"{p}link7", f"{p}tcp", xyz=(0, 0, TCP_Z)))


def build() -> str:
    links: list[Link] = []
    joints: list[Joint] = []
    build_base(links, joints)
    build_torso_and_head(links, joints)
    build_arm(links, joints, "right")
    build_arm(links, joints, "left")
    out = [
        '<?xml version="1.0"?>',
        "<!-- GENERATED by urdf/generate_robot.py: edit the dimensions there and re-run it. -->",
        "<!-- Units: m, rad, kg, s. <msarnn:motion_limits> carries acceleration and jerk limits, <msarnn:camera> each eye's image size (robot_hal/urdf_spec.py). -->",
        f'<robot name="mobile_manipulator" xmlns:msarnn="{NS}">',
    ]
    out += [f'  <material name="{n}"><color rgba="{_v(c)}"/></material>' for n, c in MATERIALS.items()]
    out += [link_xml(link) for link in links]
    out += [joint_xml(j) for j in joints]
    out.append("</robot>")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if the committed URDF differs from the generated one")
    args = ap.parse_args(argv)
    text = build()
    if args.check:
        ok = OUT.exists() and OUT.read_text() == text
        print(f"{OUT}: {'up to date' if ok else 'STALE, re-run urdf/generate_robot.py'}")
        return 0 if ok else 1
    tmp = OUT.with_suffix(".urdf.tmp")
    tmp.write_text(text)
    tmp.replace(OUT)
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
