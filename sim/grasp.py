"""Grasp assist: twin physics that holds a rigid object squeezed between both gripper fingers.

Pure friction grasps of rigid objects slip in PyBullet (a few box-contact points, no soft pads), most
of all when the object hangs off its handle with its weight acting at a lever arm. The twin therefore
models a firm grasp as a rigid link:

    assist = GraspAssist(robot, [(cup_id, -1)]).install()   # a hook in robot.step_hooks (240 Hz)
    ...                                                        # any policy closes the gripper on it
    assist.attached           # (body, link) now anchored to the hand, or None
    assist.is_holding(cup_id) # True while anchored
    assist.release()          # drop it at once (tests; the hook also does this on robot.reset)

Rule, checked after every physics substep (identical for every policy, expert or learned):
  * attach: when nothing is anchored and BOTH finger links of `robot` (r_finger_l_link,
    r_finger_r_link) touch the same graspable (body, link) with a summed contact normal force of at
    least `min_normal_force` N each, for `attach_substeps` consecutive substeps, a fixed constraint is
    created between the hand link (`hand_link`, default r_link7) and that object, holding their
    relative pose of that moment (so nothing jumps). The finger opening (sum of both fingers, m) at
    that moment is remembered.
  * release: when the finger opening has grown by more than `release_opening` m since attaching
    (the gripper opened), or when simulated time went backwards (the robot was reset), the
    constraint is removed and the object falls under ordinary physics again.
While anchored the fingers keep colliding with the object as before; the constraint only adds the
holding force (at most `max_force` N) that real rubber pads would give.

Only (body, link) pairs registered as graspable are anchored (the task registers its objects);
link -1 is a body's base. The hook never touches the robot's joints or the servo.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np
import pybullet

FINGER_LINKS = ("r_finger_l_link", "r_finger_r_link")
FINGER_JOINTS = ("r_finger_l", "r_finger_r")


@dataclass(frozen=True)
class GraspAssistConfig:
    """min_normal_force: N, per finger, a contact must push this hard to count as a squeeze;
    attach_substeps: consecutive physics substeps (1/240 s each) of a two-finger squeeze before anchoring;
    release_opening: m, growth of the summed finger opening since attaching that releases the object;
    max_force: N, the most force the anchor applies."""

    min_normal_force: float = 2.0
    attach_substeps: int = 6
    release_opening: float = 0.003
    max_force: float = 400.0

    def __post_init__(self) -> None:
        if not self.min_normal_force > 0:
            raise ValueError(f"GraspAssistConfig.min_normal_force={self.min_normal_force}: must be > 0 N")
        if self.attach_substeps < 1:
            raise ValueError(f"GraspAssistConfig.attach_substeps={self.attach_substeps}: must be >= 1")
        if not self.release_opening > 0:
            raise ValueError(f"GraspAssistConfig.release_opening={self.release_opening}: must be > 0 m")
        if not self.max_force > 0:
            raise ValueError(f"GraspAssistConfig.max_force={self.max_force}: must be > 0 N")


def _com_pose(client, body: int, link: int) -> tuple[tuple, tuple]:
    """World pose of the centre-of-mass frame of (body, link): the frame constraints are expressed in."""
    if link < 0:
        return client.getBasePositionAndOrientation(body)
    st = client.getLinkState(body, link, computeForwardKinematics=True)
    return st[0], st[1]


class GraspAssist:
    """The grasp-assist step hook of one robot and its graspable objects. See the module docstring."""

    def __init__(
        self,
        robot,
        graspables: Iterable[tuple[int, int]],
        config: GraspAssistConfig | None = None,
        hand_link: str = "r_link7",
    ) -> None:
        self.robot = robot
        self.client = robot.client
        self.config = config or GraspAssistConfig()
        self.graspables: list[tuple[int, int]] = [(int(b), int(k)) for b, k in graspables]
        if not self.graspables:
            raise ValueError("GraspAssist needs at least one graspable (body, link)")
        self._hand = robot.link_index(hand_link)
        self._fingers = tuple(robot.link_index(n) for n in FINGER_LINKS)
        self._finger_joints = tuple(robot.joint_indices[n] for n in FINGER_JOINTS)
        self._constraint: int | None = None
        self._attached: tuple[int, int] | None = None
        self._opening_at_attach = 0.0
        self._squeeze_count = 0
        self._squeeze_target: tuple[int, int] | None = None
        self._last_time = -1.0
        self.n_attach = 0  # how many times an object was anchored (diagnostics)

    # ------------------------------------------------------------------ public
    def install(self) -> "GraspAssist":
        """Append this assist's `step` to `robot.step_hooks`; returns self."""
        self.robot.step_hooks.append(self.step)
        return self

    @property
    def attached(self) -> tuple[int, int] | None:
        """The (body, link) anchored to the hand now, or None."""
        return self._attached

    def is_holding(self, body: int, link: int | None = None) -> bool:
        """Whether `body` (and `link`, when given) is anchored to the hand now."""
        if self._attached is None:
            return False
        return self._attached[0] == body and (link is None or self._attached[1] == link)

    def finger_forces(self, body: int, link: int | None = None) -> tuple[float, float]:
        """Summed contact normal force [N] of the (left, right) finger on `body` (its `link` when given)."""
        out = []
        for finger in self._fingers:
            kw = {} if link is None else {"linkIndexB": link}
            pts = self.client.getContactPoints(bodyA=self.robot.body_id, bodyB=body, linkIndexA=finger, **kw)
            out.append(float(sum(p[9] for p in pts)))
        return out[0], out[1]

    def opening(self) -> float:
        """Summed opening of both fingers [m] (0 closed, 0.08 fully open)."""
        return float(sum(s[0] for s in self.client.getJointStates(self.robot.body_id, self._finger_joints)))

    def release(self) -> None:
        """Remove the anchor (if any) at once."""
        if self._constraint is not None:
            self.client.removeConstraint(self._constraint)
        self._constraint = None
        self._attached = None
        self._squeeze_count = 0
        self._squeeze_target = None

    # ------------------------------------------------------------------ the hook
    def step(self) -> None:
        """Called after every physics substep: attach or release per the module docstring's rule."""
        now = float(self.robot.sim_time)
        if now < self._last_time:  # robot.reset(): start over
            self.release()
        self._last_time = now
        if self._attached is not None:
            if self.opening() > self._opening_at_attach + self.config.release_opening:
                self.release()
            return
        squeezed = self._squeezed_object()
        if squeezed is None:
            self._squeeze_target, self._squeeze_count = None, 0
            return
        if squeezed == self._squeeze_target:
            self._squeeze_count += 1
        else:
            self._squeeze_target, self._squeeze_count = squeezed, 1
        if self._squeeze_count < self.config.attach_substeps:
            return
        self._attach(*squeezed)

    def _squeezed_object(self) -> tuple[int, int] | None:
        f = self.config.min_normal_force
        for body, link in self.graspables:
            left, right = self.finger_forces(body, link)
            if left >= f and right >= f:
                return body, link
        return None

    def _attach(self, body: int, link: int) -> None:
        c = self.client
        hand_pos, hand_quat = _com_pose(c, self.robot.body_id, self._hand)
        obj_pos, obj_quat = _com_pose(c, body, link)
        inv_pos, inv_quat = c.invertTransform(hand_pos, hand_quat)
        rel_pos, rel_quat = c.multiplyTransforms(inv_pos, inv_quat, obj_pos, obj_quat)
        cid = c.createConstraint(
            self.robot.body_id, self._hand, body, link, pybullet.JOINT_FIXED, [0, 0, 0],
            parentFramePosition=rel_pos, childFramePosition=[0, 0, 0],
            parentFrameOrientation=rel_quat, childFrameOrientation=[0, 0, 0, 1],
        )
        c.changeConstraint(cid, maxForce=self.config.max_force)
        self._constraint = cid
        self._attached = (body, link)
        self._opening_at_attach = self.opening()
        self._squeeze_count = 0
        self._squeeze_target = None
        self.n_attach += 1


def relative_pose(client, a: tuple[int, int], b: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Pose of (body, link) `b`'s centre-of-mass frame in `a`'s: position (3,) [m], quaternion (4,) xyzw."""
    pa, qa = _com_pose(client, *a)
    pb, qb = _com_pose(client, *b)
    ip, iq = client.invertTransform(pa, qa)
    p, q = client.multiplyTransforms(ip, iq, pb, qb)
    return np.array(p), np.array(q)
