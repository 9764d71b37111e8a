"""Take Kettle (grasping with orientation variation): grasp a kettle by its handle at its current yaw and lift it.

Object (urdf/objects/kettle.urdf): a cylindrical body (15 cm across, 18 cm high, with lid knob and
spout) and a D-shaped side handle as a second link (`handle`, fixed joint), ~1.0 kg. It stands on the
table at KETTLE_XY jittered by a uniform offset of half-width `config.position_jitter`; its yaw —
the heading of the handle (local +x), nominally HANDLE_YAW, back towards the robot's right hand — is
jittered by `config.yaw_jitter` (the scenarios use ±0.3 rad; the expert is checked to ±30°); its size
by `config.size_scale`. Draw order from `self.rng`: dx, dy, dyaw.

Stages (paper, Table II):
  grasp: latched — at some step the handle was held in the closed gripper: the grasp anchor
         (sim.grasp) holds the handle link, or both fingers touch the handle link.
  lift:  the kettle is held now (as above) and its body centre has been at least LIFT_HEIGHT m above
         its initial height for the last HOLD_STEPS control steps (1 s at 10 Hz) in a row. Evaluated
         on the current state, so it must still hold at the episode's end.

Grasping uses the twin's grasp assist (sim.grasp), the same for every policy.

Expert (`TakeKettleExpert`, via `make_expert()`): drive forward to the working pose while the arm
moves above the handle's grip bar; approach and descend onto the bar top-down with the gripper yaw
across the bar at the handle's CURRENT yaw; close; lift by EXPERT_LIFT m; hold until the episode
ends. Each phase plans from the kettle pose observed when it starts. One way (sim.experts, "One
way"): every goal is solved from the reference posture KETTLE_POSTURE and pulled towards it, and of
the two mirror grasp yaws the one whose solution lies nearer that posture wins — before
2026-12-21 the expert took "the one reached sooner" from the current arm pose, and its
demonstrations split between three arm branches inside one start × placement cell.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet

from sim.experts import ExpertContext, body_pose, top_down_grasps
from sim.grasp import GraspAssist
from sim.phases import PhaseExpert, top_down_grasp
from sim.tasks.base import Task, register

OBJECT_DIR = Path(__file__).resolve().parents[2] / "urdf" / "objects"
KETTLE_URDF = OBJECT_DIR / "kettle.urdf"

# nominal layout, world frame [m, rad]
KETTLE_XY = (0.53, -0.10)
HANDLE_YAW = -2.45  # heading of the handle (kettle local +x): back towards the robot's right hand
# kettle dimensions at size_scale 1 [m] (must match the URDF)
BODY_HALF_HEIGHT = 0.09
GRIP_X, GRIP_Z = 0.0985, 0.075  # middle of the handle loop under the grip bar; the bar's centre height
GRIP_HALF_THICKNESS = 0.009
# stage thresholds
LIFT_HEIGHT = 0.10  # m above the initial height
HOLD_STEPS = 10  # control steps (1 s at 10 Hz)
# expert
EXPERT_LIFT = 0.16  # m
SQUEEZE = 0.005  # m, the closing target lies this far inside the bar's faces
WORK_X = 0.0
#: The expert's reference arm posture r_j1..r_j7 [rad]: the nominal scene's pre-grasp configuration of the
#: branch most of the old demonstrations took (j3 ≈ −1.56, j5 ≈ +1.69; docs/datasets.md, "One way").
KETTLE_POSTURE = (1.69, -0.58, -1.56, 1.78, 1.69, -1.63, 0.40)


@register
class TakeKettle(Task):
    name = "take_kettle"
    stage_names = ("grasp", "lift")
    latched_stages = ("grasp",)
    target_body_attr = "kettle_id"

    def build(self) -> None:
        c, cfg, rng = self.client, self.config, self.rng
        top = self.world.table.center[2]
        self.scale = float(cfg.size_scale)
        j = cfg.position_jitter
        xy = np.array(KETTLE_XY) + np.array(cfg.object_offset) + rng.uniform(-j, j, size=2)
        yaw = HANDLE_YAW + float(rng.uniform(-cfg.yaw_jitter, cfg.yaw_jitter))
        z = top + self.scale * BODY_HALF_HEIGHT
        self.kettle_id = c.loadURDF(str(KETTLE_URDF), [*xy, z], pybullet.getQuaternionFromEuler([0, 0, yaw]),
                                    globalScaling=self.scale)
        self.handle_link = 0  # the only child link (kettle.urdf: body -> handle)
        self.assist = GraspAssist(self.world.robot, [(self.kettle_id, self.handle_link)]).install()
        self.initial = {"xy": xy.copy(), "yaw": yaw, "z": z}
        self._raised_steps = 0

    def keypoints(self) -> np.ndarray:
        """(1, 3): the middle of the handle's grip bar, world frame."""
        kettle = body_pose(self.client, self.kettle_id)
        return (kettle @ np.array([GRIP_X * self.scale, 0.0, GRIP_Z * self.scale, 1.0]))[None, :3]

    # ------------------------------------------------------------------ stage checks
    def handle_held(self) -> bool:
        """The handle is anchored to the hand, or both fingers touch the handle link."""
        if self.assist.is_holding(self.kettle_id, self.handle_link):
            return True
        robot = self.world.robot
        return all(
            len(self.client.getContactPoints(bodyA=robot.body_id, bodyB=self.kettle_id,
                                             linkIndexA=robot.link_index(f), linkIndexB=self.handle_link)) > 0
            for f in ("r_finger_l_link", "r_finger_r_link")
        )

    def height_gain(self) -> float:
        """m the kettle's body centre is above its initial height."""
        return float(self.client.getBasePositionAndOrientation(self.kettle_id)[0][2] - self.initial["z"])

    def update(self) -> np.ndarray:
        held = self.handle_held()
        raised = held and self.height_gain() >= LIFT_HEIGHT
        self._raised_steps = self._raised_steps + 1 if raised else 0
        grasp = bool(self.flags[0]) or held
        self.flags[:] = (grasp, self._raised_steps >= HOLD_STEPS)
        return self.flags

    def make_expert(self) -> "TakeKettleExpert":
        return TakeKettleExpert(self)


class TakeKettleExpert(PhaseExpert):
    """Scripted grasp-and-lift of the kettle (see the module docstring). Deterministic given the world."""

    def __init__(self, task: TakeKettle) -> None:
        self.task = task
        super().__init__(ExpertContext(task.world.robot, posture=KETTLE_POSTURE))

    def grasp_candidates(self) -> list[np.ndarray]:
        """TCP poses (4, 4) pinching the grip bar top-down: both mirror yaws along the bar."""
        t = self.task
        return top_down_grasps(body_pose(t.client, t.kettle_id), [GRIP_X * t.scale, 0.0, GRIP_Z * t.scale])

    def phases(self):
        t = self.task
        return top_down_grasp(self.grasp_candidates, WORK_X, max(0.0, GRIP_HALF_THICKNESS * t.scale - SQUEEZE),
                              lambda: t.assist.is_holding(t.kettle_id), lift_dz=EXPERT_LIFT, lift_speed=0.12)
