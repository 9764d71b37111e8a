"""open_microwave: pull a microwave's hinged door open by its handle (articulated-object task).

Scene: `urdf/objects/microwave.urdf` stands on the table, its front (door) facing the robot. The door
is hinged on its right (-y) vertical edge; joint `door_hinge` turns about the body's +z, 0 = closed,
a positive angle swings the free edge (with the vertical handle bar) toward the robot. The hinge has
joint friction (a zero-velocity motor of `DOOR_FRICTION` N·m) and a little damping, so the door
stays where it is left. The microwave's (x, y, yaw) are jittered around `NOMINAL_OFFSET` from the
table centre (uniform, ±`config.position_jitter` m, ±`config.yaw_jitter` rad); its size is scaled
by `config.size_scale` (PyBullet globalScaling).

Stages (the paper's two-stage criteria, from privileged state; `update()` once per control step):
    insert — latched: a finger link touches the handle or the door while the TCP is at the handle
             (within `INSERT_RADIUS` of the bar's axis, between its ends); i.e. the fingers engaged it.
    pull   — current state: the door angle exceeds `OPEN_ANGLE` (60°) now.

The expert (`OpenMicrowaveExpert`): drive to the working pose, pre-grasp in front of the handle,
approach, close on the bar (a friction grip: pads of lateral friction 1.2 on a bar of 1.2; no grasp
assist needed), pull the handle along the door's arc about the hinge axis to 85° (planned from the
hinge pose and the door angle observed when the pull starts; the wrist turns with the door) while the
base backs off, open, retreat along the gripper axis, and hold. Reset with the TCP already at the
handle (a DAgger takeover after the learner's reach), it opens, centres the bar between the pads
from where it is, closes and pulls: the expert relabels the learner's grasp and pull, not only its
approach. The working base pose is straight ahead of the start (the robot keeps its lateral place and
heading) at a fixed x of the table's frame — where a microwave without jitter would stand its closed
handle `WORK_OFFSET[0]` ahead — and the arm reaches the handle wherever its jitter, placement and the
start put it, as take_kettle's and place_coffee's arms do. The grasp approaches along the robot's heading
too, whatever the microwave's yaw (the bar is a vertical cylinder, so any horizontal approach closes on
it), and only the pull follows the door's arc. From 2026-12-22 to 2026-12-25 the base drove sideways and
in depth to put the closed handle at a fixed place in its frame: the learnt base then drove ~75 % of the
lateral way from ±15 cm starts and stopped ±2–4 cm off in depth, beyond the grasp's tolerance, where
the learnt arm, reaching from a straight drive, misses sideways by ~1 cm (docs/model.md, "Fifteenth
session"). Until 2026-12-22 the robot turned to face the microwave: its ±0.2 rad yaw jitter, which 32×64
images barely show, moved the working base sideways by up to ±11 cm, and the demonstrations' lateral
drive was not a function of what the cameras see (docs/model.md, "open_microwave: a working pose the
images tell").
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Callable

import numpy as np
import pybullet

from robot_hal.interface import BASE_X, BASE_Y, BASE_YAW
from sim.experts import (
    WAYPOINT_IK, ExpertContext, heading, min_jerk_fractions, pose, rotation_z, steps_for, with_base, with_fingers,
)
from sim.phases import (CartesianMove, GripperMove, Hold, JointMove, PhaseExpert, PlannedPhase, stretch_to_fit)
from sim.tasks.base import Task, register

OBJECT_DIR = Path(__file__).resolve().parents[2] / "urdf" / "objects"
MICROWAVE_URDF = OBJECT_DIR / "microwave.urdf"

NOMINAL_OFFSET = (0.14, -0.05)  # m, microwave footprint centre relative to the table-top centre (x, y)
DOOR_FRICTION = 0.3  # N·m, hinge friction (velocity motor holding 0 rad/s with this much torque)
DOOR_DAMPING = 0.2  # N·m·s/rad
OPEN_ANGLE = math.radians(60.0)
INSERT_RADIUS = 0.04  # m (at size_scale 1), TCP distance from the handle axis that counts as "at the handle"
HANDLE_HALF_LENGTH = 0.08  # m (at size_scale 1), half the bar's length (urdf)


@register
class OpenMicrowave(Task):
    name = "open_microwave"
    stage_names = ("insert", "pull")
    latched_stages = ("insert",)
    target_body_attr = "body_id"

    def build(self) -> None:
        c, cfg, table = self.client, self.config, self.world.table
        jx, jy = self.rng.uniform(-cfg.position_jitter, cfg.position_jitter, size=2)
        yaw = float(self.rng.uniform(-cfg.yaw_jitter, cfg.yaw_jitter))
        ox, oy = cfg.object_offset
        pos = [table.center[0] + NOMINAL_OFFSET[0] + ox + jx, table.center[1] + NOMINAL_OFFSET[1] + oy + jy,
               table.center[2]]
        self.body_id = c.loadURDF(
            str(MICROWAVE_URDF), basePosition=pos, baseOrientation=c.getQuaternionFromEuler([0, 0, yaw]),
            globalScaling=cfg.size_scale,
        )
        joints = {c.getJointInfo(self.body_id, j)[1].decode(): j for j in range(c.getNumJoints(self.body_id))}
        links = {c.getJointInfo(self.body_id, j)[12].decode(): j for j in range(c.getNumJoints(self.body_id))}
        self.hinge_joint = joints["door_hinge"]
        self.door_link = links["door"]
        self.handle_link = links["handle"]
        c.setJointMotorControl2(self.body_id, self.hinge_joint, pybullet.VELOCITY_CONTROL, targetVelocity=0.0,
                                force=DOOR_FRICTION)
        c.changeDynamics(self.body_id, self.door_link, jointDamping=DOOR_DAMPING)
        robot = self.world.robot
        self._finger_links = (robot.link_index("r_finger_l_link"), robot.link_index("r_finger_r_link"))
        self._scale = float(cfg.size_scale)
        # the closed handle's x had the microwave no jitter (of its position or yaw): where the expert's base stops
        handle_p = self._link_frame(self.handle_link)[0]
        body = rotation_z(yaw).T @ (handle_p - np.asarray(pos))
        self.nominal_handle_x = float(table.center[0] + NOMINAL_OFFSET[0] + ox + body[0])

    def keypoints(self) -> np.ndarray:
        """(1, 3): the centre of the handle bar (it moves with the door), world frame."""
        return self.handle_frame()[0][None, :]

    # ------------------------------------------------------------------ privileged state
    def door_angle(self) -> float:
        """The door's opening angle [rad] (0 closed, positive open)."""
        return float(self.client.getJointState(self.body_id, self.hinge_joint)[0])

    def _link_frame(self, link: int) -> tuple[np.ndarray, np.ndarray]:
        st = self.client.getLinkState(self.body_id, link, computeForwardKinematics=True)
        rot = np.array(self.client.getMatrixFromQuaternion(st[5])).reshape(3, 3)
        return np.array(st[4]), rot

    def handle_frame(self, angle: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """World pose (position (3,), rotation (3, 3)) of the handle-bar frame (centre of the bar; its z
        along the bar, -x pointing out of the door's face) with the door at `angle` [rad] (now when None)."""
        hinge_p, hinge_r = self._link_frame(self.door_link)  # the door frame lies on the hinge axis
        handle_p, handle_r = self._link_frame(self.handle_link)
        if angle is None:
            return handle_p, handle_r
        # the door frame's z is the hinge axis (+z of the body); turn the current frame by the difference
        turn = hinge_r @ rotation_z(angle - self.door_angle()) @ hinge_r.T
        return hinge_p + turn @ (handle_p - hinge_p), turn @ handle_r

    def hinge_axis(self) -> tuple[np.ndarray, np.ndarray]:
        """A point on the hinge axis (3,) and its unit direction (3,) (positive angle = right-hand turn about it)."""
        p, r = self._link_frame(self.door_link)
        return p, r[:, 2]

    def tcp_at_handle(self) -> bool:
        """Whether the TCP lies within INSERT_RADIUS of the bar's axis, between the bar's ends."""
        tcp, _ = self.world.robot.link_pose("r_tcp")
        p, r = self.handle_frame()
        local = r.T @ (tcp - p)
        return bool(math.hypot(local[0], local[1]) <= INSERT_RADIUS * self._scale
                    and abs(local[2]) <= HANDLE_HALF_LENGTH * self._scale)

    def fingers_touch_door(self) -> bool:
        """Whether any finger link touches the handle or the door (contacts after the last substep)."""
        c, rid = self.client, self.world.robot.body_id
        for finger in self._finger_links:
            for link in (self.handle_link, self.door_link):
                if c.getContactPoints(bodyA=rid, bodyB=self.body_id, linkIndexA=finger, linkIndexB=link):
                    return True
        return False

    # ------------------------------------------------------------------ Task
    def update(self) -> np.ndarray:
        if not self.flags[0] and self.fingers_touch_door() and self.tcp_at_handle():
            self.flags[0] = True
        self.flags[1] = self.door_angle() > OPEN_ANGLE
        return self.flags

    def make_expert(self) -> "OpenMicrowaveExpert":
        return OpenMicrowaveExpert(self)


# ---------------------------------------------------------------------- the expert
PREGRASP_BACK = 0.08  # m, pre-grasp TCP distance in front of the bar (along the door's outward normal)
GRASP_DEPTH = 0.004  # m, TCP this far past the bar's axis toward the door (bar well between the pads)
WORK_OFFSET = (0.56, 0.04)  # m, the closed handle's position in the base frame at the working pose (x, y)
PULL_ANGLE = math.radians(85.0)  # door angle the pull aims for (> OPEN_ANGLE with margin)
PULL_BASE_SHIFT = (-0.16, -0.06)  # m, base displacement over the pull, in the working base frame (x, y)
PULL_REACH_Y = -0.08  # m, the handle further right than this in the base frame (y) when the pull starts: the base
# also moves right by the excess over the pull (the arm alone cannot follow the door's arc from there)
PULL_SPEED = 0.7  # rad/s peak door rate during the pull
PREGRASP_OPENING = 0.03  # m per finger before closing on the bar (r = 12 mm): 18 mm clearance a side
RETREAT = 0.08  # m the TCP backs out of the handle along the gripper axis after releasing


class ArcPull(PlannedPhase):
    """Pull the grasped handle along the door's arc: the door angle (observed at the phase start) goes to
    `angle` on a min-jerk profile, the TCP follows the handle frame at each angle (the grasp offset
    `grasp()` (4, 4) in the handle frame stays fixed, so the wrist turns with the door), and the base
    shifts by `base_shift(q)` (x, y in the base frame of the phase start q) meanwhile. Slowed down, like
    CartesianMove, until no DoF needs more than 0.9 of its per-period step limit."""

    def __init__(self, name: str, task: OpenMicrowave, grasp: Callable[[], np.ndarray], angle: float,
                 base_shift: Callable[[np.ndarray], tuple[float, float]], speed: float = PULL_SPEED) -> None:
        super().__init__(name)
        self.task, self.grasp, self.angle = task, grasp, angle
        self.base_shift, self.speed = base_shift, speed

    def plan(self, ctx: ExpertContext, q: np.ndarray) -> np.ndarray:
        a0, grasp = self.task.door_angle(), self.grasp()
        shift = rotation_z(float(q[BASE_YAW]))[:2, :2] @ np.asarray(self.base_shift(q))
        def path_of(n: int) -> tuple[np.ndarray, int]:  # the handle along the door's arc, the base sliding along
            path, cur, failures = np.empty((n, len(q))), np.array(q, dtype=np.float64), 0
            for k, s in enumerate(min_jerk_fractions(n)):
                p, r = self.task.handle_frame(a0 + s * (self.angle - a0))
                cur[BASE_X:BASE_Y + 1] = q[BASE_X:BASE_Y + 1] + s * shift
                cur, ok = ctx.ik(pose(p, r) @ grasp, cur, WAYPOINT_IK)
                failures += 0 if ok else 1
                path[k] = cur
            return path, failures

        return stretch_to_fit(ctx, q, steps_for(np.array([self.angle - a0]), np.array([self.speed * ctx.dt]), 2), path_of)


class OpenMicrowaveExpert(PhaseExpert):
    """Scripted expert of open_microwave (see the module docstring); deterministic given the world."""

    def __init__(self, task: OpenMicrowave) -> None:
        self.task = task
        super().__init__(ExpertContext(task.world.robot))

    def _grasp_options(self, base_yaw: float) -> list[np.ndarray]:
        """TCP poses (4, 4) in the handle frame that grasp the bar: the TCP `GRASP_DEPTH` past the bar's
        axis, approaching along the robot's heading `base_yaw` [rad] (into the door for a microwave that
        faces the robot square; turned by the microwave's yaw jitter otherwise), fingers closing across
        the bar; the TCP x axis up along the bar first (from the drive's arm pose the wrist then turns
        through the pull far from its limits), down as the fallback."""
        depth = GRASP_DEPTH * self.task._scale
        p, r = self.task.handle_frame()
        # the handle frame of a door facing the robot square: its -x points out of the door, along -heading
        square = rotation_z(base_yaw - heading(r)) @ r
        local = r.T @ square  # (3, 3) that square frame seen from the handle frame
        return [pose(local[:, 0] * depth, local @ np.column_stack([[0.0, 0.0, up], [0.0, -up, 0.0], [1.0, 0.0, 0.0]]))
                for up in (1.0, -1.0)]

    def _work_base(self, q: np.ndarray) -> np.ndarray:
        """(3,) base (x, y, yaw) of the working pose, from the start q: straight ahead, the start's lateral place
        and heading kept, to the x at which a microwave without jitter would stand its closed handle
        WORK_OFFSET[0] ahead — the same for every microwave of the episode's table; the arm reaches the handle
        wherever its jitter, placement and the start put it (the module docstring)."""
        return np.array([self.task.nominal_handle_x - WORK_OFFSET[0], float(q[BASE_Y]), float(q[BASE_YAW])])

    def _pull_shift(self, q: np.ndarray) -> tuple[float, float]:
        """(x, y) [m] the base moves over the pull, in the base frame of q (the pull's start): PULL_BASE_SHIFT,
        and sideways as far as the handle stands right of PULL_REACH_Y — zero for most episodes, growing
        continuously with the handle's place where the arm's reach would end before the door's arc does."""
        p, _ = self.task.handle_frame(0.0)
        local = rotation_z(float(q[BASE_YAW]))[:2, :2].T @ (p[:2] - q[BASE_X:BASE_Y + 1])
        return PULL_BASE_SHIFT[0], PULL_BASE_SHIFT[1] + min(0.0, float(local[1]) - PULL_REACH_Y)

    def phases(self) -> list:
        task = self.task
        plan: dict = {}

        def handle_world(ctx, q, back):
            p, r = task.handle_frame()
            return pose(p, r) @ plan["grasp"] @ pose([0.0, 0.0, -back])

        def first_reached(ctx, q, q_from, back):  # the first grasp option IK reaches `back` m before, from q_from
            handle = pose(*task.handle_frame())
            for g in self._grasp_options(float(q[BASE_YAW])):
                sol, ok = ctx.ik(handle @ g @ pose([0.0, 0.0, -back]), q_from)
                if ok:
                    break
            plan["grasp"] = g
            return sol, ok

        def drive(ctx, q):
            sol, ok = first_reached(ctx, q, with_base(q, self._work_base(q)), PREGRASP_BACK * task._scale)
            ctx.ik_failures += 0 if ok else 1
            return with_fingers(sol, PREGRASP_OPENING * task._scale)

        def regrasp(ctx, q):  # reset with the TCP already at the handle: the grasp reached from here
            first_reached(ctx, q, q, 0.0)
            return handle_world(ctx, q, 0.0)

        if task.tcp_at_handle():  # a DAgger takeover at the handle: open, centre the bar between the pads, pull
            reach = [GripperMove("open", PREGRASP_OPENING * task._scale, speed=0.9),
                     CartesianMove("approach", regrasp, speed=0.15)]
        else:
            reach = [JointMove("drive", drive, speed=0.85),
                     CartesianMove("approach", lambda ctx, q: handle_world(ctx, q, 0.0), speed=0.15)]
        return [
            *reach,
            GripperMove("close", 0.0, speed=0.9),
            Hold("squeeze", 2),
            ArcPull("pull", task, lambda: plan["grasp"], PULL_ANGLE, self._pull_shift),
            GripperMove("release", PREGRASP_OPENING * task._scale, speed=0.9),
            CartesianMove("retreat", lambda ctx, q: ctx.tcp_pose(q) @ pose([0.0, 0.0, -RETREAT]), speed=0.2),
            Hold("rest", 1),
        ]

