"""Place Coffee (rigid-object placement): pick a coffee cup up by its handle and set it on a coaster.

Objects (urdf/objects/): `coffee_cup.urdf` (a cylinder 8 cm across, 10 cm high, 0.25 kg, with a handle
tab on its local +x side) and `coaster.urdf` (a disc 12 cm across, 6 mm thick). Both stand on the
table; the cup's (x, y) and the coaster's (x, y) are jittered independently by a uniform offset of
half-width `config.position_jitter` around their nominal places (CUP_XY, COASTER_XY, world frame),
the cup's yaw by `config.yaw_jitter` around CUP_YAW (the heading of its handle: towards the robot's
right hand), the cup's size by `config.size_scale` (the coaster keeps its size). Draw order from
`self.rng`: cup dx, dy, coaster dx, dy, cup dyaw.

Stages (paper, Table II), both evaluated on the current state after every control step:
  coarse:  the cup rests on the coaster: cup and coaster in contact, the cup's centre within the
           coaster's radius horizontally, the cup not held (no grasp anchor, no finger touching it)
           and at rest (|v| < REST_SPEED m/s, |ω| < REST_SPIN rad/s).
  precise: coarse, and the cup upright (tilt of its axis < MAX_TILT_DEG) with its centre within
           PRECISE_RADIUS m of the coaster's centre (horizontally).

Grasping uses the twin's grasp assist (sim.grasp): the cup is anchored to the hand while both
fingers squeeze it, for every policy alike.

Expert (`PlaceCoffeeExpert`, via `make_expert()`): drive forward to the working pose while the arm
moves above the handle; descend onto the handle top-down (gripper yaw across the handle, the yaw
of the two mirror choices that is reached sooner); close; lift; carry the cup above the coaster
(from the cup-in-hand pose measured after the lift, so the cup's centre lands on the coaster's,
upright); lower until the cup nearly touches; open; retreat upwards. Each phase plans from the
poses observed when it starts. Reset with the cup already in hand (a DAgger takeover after the
learner's grasp), it lifts the cup clear of the table and carries on from the carry: the expert
relabels the learner's carry and placement too, not only its reach.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pybullet

from sim.experts import ExpertContext, body_pose, heading, pose, rotation_z, top_down_grasps, translated
from sim.grasp import GraspAssist
from sim.phases import CartesianMove, GripperMove, Hold, PhaseExpert, top_down_grasp
from sim.tasks.base import Task, register

OBJECT_DIR = Path(__file__).resolve().parents[2] / "urdf" / "objects"
CUP_URDF = OBJECT_DIR / "coffee_cup.urdf"
COASTER_URDF = OBJECT_DIR / "coaster.urdf"

# nominal layout, world frame [m, rad]
CUP_XY = (0.46, -0.25)
COASTER_XY = (0.47, -0.05)
CUP_YAW = -2.2  # heading of the handle (cup local +x): back towards the robot's right
# object dimensions at size_scale 1 [m] (must match the URDFs)
CUP_RADIUS, CUP_HEIGHT = 0.04, 0.10
HANDLE_X, HANDLE_TOP = 0.052, 0.045  # handle centre's radial offset, its top above the cup centre
HANDLE_HALF_THICKNESS = 0.007
COASTER_RADIUS, COASTER_THICKNESS = 0.06, 0.006
# stage thresholds
REST_SPEED, REST_SPIN = 0.02, 0.3  # m/s, rad/s
MAX_TILT_DEG = 10.0
PRECISE_RADIUS = 0.02  # m
# expert
GRASP_BELOW_TOP = 0.022  # m, TCP this far below the handle's top (the palm clears the cup's rim)
WORK_X = 0.0  # base x of the working pose
SQUEEZE = 0.005  # m, the closing target lies this far inside the handle's faces (firm squeeze)
LIFT_CLEARANCE = 0.08  # m, the held cup's bottom above the table before a carry that starts from a takeover


def tilt_deg(rotation: np.ndarray) -> float:
    """Angle [deg] between a body's z axis and the world's vertical."""
    return math.degrees(math.acos(float(np.clip(rotation[2, 2], -1.0, 1.0))))


@register
class PlaceCoffee(Task):
    name = "place_coffee"
    stage_names = ("coarse", "precise")
    target_body_attr = "cup_id"

    def build(self) -> None:
        c, cfg, rng = self.client, self.config, self.rng
        top = self.world.table.center[2]
        self.scale = float(cfg.size_scale)
        j = cfg.position_jitter
        off = np.array(cfg.object_offset)
        cup_xy = np.array(CUP_XY) + off + rng.uniform(-j, j, size=2)
        coaster_xy = np.array(COASTER_XY) + off + rng.uniform(-j, j, size=2)
        cup_yaw = CUP_YAW + float(rng.uniform(-cfg.yaw_jitter, cfg.yaw_jitter))
        self.coaster_id = c.loadURDF(str(COASTER_URDF), [*coaster_xy, top + COASTER_THICKNESS / 2], [0, 0, 0, 1])
        quat = pybullet.getQuaternionFromEuler([0, 0, cup_yaw])
        self.cup_id = c.loadURDF(str(CUP_URDF), [*cup_xy, top + self.scale * CUP_HEIGHT / 2], quat,
                                 globalScaling=self.scale)
        self.assist = GraspAssist(self.world.robot, [(self.cup_id, -1)]).install()
        self.initial = {"cup_xy": cup_xy.copy(), "coaster_xy": coaster_xy.copy(), "cup_yaw": cup_yaw}

    def keypoints(self) -> np.ndarray:
        """(2, 3): the cup's centre and the coaster's centre, world frame."""
        c = self.client
        return np.array([c.getBasePositionAndOrientation(self.cup_id)[0],
                         c.getBasePositionAndOrientation(self.coaster_id)[0]], dtype=np.float64)

    # ------------------------------------------------------------------ stage checks
    def cup_held(self) -> bool:
        """The cup is anchored to the hand or touched by either finger."""
        return self.assist.is_holding(self.cup_id) or any(self.world.robot.finger_contacts(self.cup_id))

    def measure(self) -> dict:
        """Privileged facts the stages use: distance [m], tilt [deg], contact, rest, held."""
        c = self.client
        cup = body_pose(c, self.cup_id)
        coaster = body_pose(c, self.coaster_id)
        v, w = c.getBaseVelocity(self.cup_id)
        return {
            "distance": float(np.linalg.norm(cup[:2, 3] - coaster[:2, 3])),
            "tilt_deg": tilt_deg(cup[:3, :3]),
            "contact": len(c.getContactPoints(bodyA=self.cup_id, bodyB=self.coaster_id)) > 0,
            "at_rest": float(np.linalg.norm(v)) < REST_SPEED and float(np.linalg.norm(w)) < REST_SPIN,
            "held": self.cup_held(),
        }

    def update(self) -> np.ndarray:
        m = self.measure()
        coarse = m["contact"] and m["distance"] <= COASTER_RADIUS and not m["held"] and m["at_rest"]
        precise = coarse and m["tilt_deg"] < MAX_TILT_DEG and m["distance"] < PRECISE_RADIUS
        self.flags[:] = (coarse, precise)
        return self.flags

    def make_expert(self) -> "PlaceCoffeeExpert":
        return PlaceCoffeeExpert(self)


class PlaceCoffeeExpert(PhaseExpert):
    """Scripted pick-and-place of the cup (see the module docstring). Deterministic given the world."""

    def __init__(self, task: PlaceCoffee) -> None:
        self.task = task
        super().__init__(ExpertContext(task.world.robot))

    # ------------------------------------------------------------------ geometry from privileged state
    def grasp_candidates(self) -> list[np.ndarray]:
        """TCP poses (4, 4) pinching the handle top-down: both mirror yaws across the handle."""
        t = self.task
        return top_down_grasps(body_pose(t.client, t.cup_id), [HANDLE_X * t.scale, 0.0, HANDLE_TOP * t.scale - GRASP_BELOW_TOP])

    def place_pose(self, ctx: ExpertContext, clearance: float) -> np.ndarray:
        """TCP pose (4, 4) that puts the cup upright, centred over the coaster, its bottom `clearance` m
        above the coaster's top — from the cup's pose in the hand measured now."""
        t = self.task
        tcp = body_pose(t.client, t.world.robot.body_id, t.world.robot.link_index("r_tcp"))
        cup = body_pose(t.client, t.cup_id)
        cup_in_tcp = np.linalg.solve(tcp, cup)
        coaster = body_pose(t.client, t.coaster_id)
        z = coaster[2, 3] + COASTER_THICKNESS / 2 + t.scale * CUP_HEIGHT / 2 + clearance
        cup_goal = pose([coaster[0, 3], coaster[1, 3], z], rotation_z(heading(cup[:3, :3])))
        return cup_goal @ np.linalg.inv(cup_in_tcp)

    # ------------------------------------------------------------------ phases
    def lift_clear(self, ctx: ExpertContext, q: np.ndarray) -> np.ndarray:
        """TCP pose (4, 4) that lifts the held cup until its bottom is LIFT_CLEARANCE m above the table
        (no higher than it is already)."""
        t = self.task
        cup = body_pose(t.client, t.cup_id)
        bottom = cup[2, 3] - t.scale * CUP_HEIGHT / 2 - t.world.table.center[2]
        return translated(ctx.tcp_pose(q), dz=max(0.0, LIFT_CLEARANCE - bottom))

    def phases(self):
        t = self.task
        if t.assist.is_holding(t.cup_id):  # reset with the cup in hand (a DAgger takeover): lift, carry, place
            grasp = [CartesianMove("lift", self.lift_clear, speed=0.15)]
        else:
            grasp = top_down_grasp(self.grasp_candidates, WORK_X, max(0.0, HANDLE_HALF_THICKNESS * t.scale - SQUEEZE),
                                   lambda: t.assist.is_holding(t.cup_id), lift_dz=0.08, lift_speed=0.15)
        return [
            *grasp,
            CartesianMove("carry", lambda ctx, q: self.place_pose(ctx, 0.04), speed=0.2),
            CartesianMove("lower", lambda ctx, q: self.place_pose(ctx, 0.003), speed=0.08),
            GripperMove("open", 0.03, speed=0.8),
            CartesianMove("retreat", lambda ctx, q: translated(ctx.tcp_pose(q), dz=0.10), speed=0.15),
            Hold("rest", 1),
        ]
