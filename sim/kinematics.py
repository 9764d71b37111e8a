"""Right-arm kinematics on pytorch-kinematics: FK, geometric Jacobian and a damped-least-squares IK.

    arm = ArmKinematics()                         # chain torso_link -> r_tcp of urdf/mobile_manipulator.urdf
    T = arm.fk(q7)                                # (4, 4) float64 pose of r_tcp in the torso_link frame
    J = arm.jacobian(q7)                          # (6, 7): rows vx vy vz wx wy wz, in the torso_link frame
    goal = arm.world_to_chain(T_world, motor13)   # a world-frame target in the chain base frame
    q7, ok, pos_err, rot_err = arm.ik(goal, q_init=motor13[ARM])

Frames: the chain base is `base_link` (default torso_link); `chain_base_in_world(motor)` gives its
world pose from the 13-D motor vector (base x, y, yaw and torso lift, motor indices 9..12; the
odometry frame is the world frame). Units: m, rad. Arrays are numpy float64; q7 is (7,) in motor
order r_j1..r_j7.

IK: damped least squares, warm-started at `q_init`, joint limits enforced by clipping every
iterate; position+orientation by default (`IKConfig.orientation_weight` = 0 for position only).
Converged when pos_err <= pos_tol and (position-only or rot_err <= rot_tol). Deterministic (no
random restarts). The chain is built in float64. Importing this module does not change torch's
thread settings.

pytorch-kinematics does not know the project's `<msarnn:motion_limits>` element (see
robot_hal.urdf_spec), so namespaced elements are removed before the URDF text is handed to it.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytorch_kinematics as pk
import torch

from robot_hal.interface import ARM, BASE_AND_LIFT
from robot_hal.urdf_spec import DEFAULT_URDF, MOTOR_NAMES, load_robot_spec

ARM_JOINTS = MOTOR_NAMES[ARM]
BASE_JOINTS = ("base_x", "base_y", "base_yaw", "torso_lift")  # motor order BASE_AND_LIFT


def plain_urdf_text(path: str | Path) -> str:
    """The URDF text without namespaced extension elements (what pytorch-kinematics can read silently)."""
    root = ET.fromstring(Path(path).read_bytes())
    for parent in list(root.iter()):
        for child in list(parent):
            if child.tag.startswith("{"):
                parent.remove(child)
    return ET.tostring(root, encoding="unicode")


@dataclass(frozen=True)
class IKConfig:
    """max_iters: DLS iterations; damping: λ (m-equivalent); max_step: rad per iteration and joint;
    pos_tol [m], rot_tol [rad]: convergence; orientation_weight: weight of the rotation error
    (m per rad; 0 = position only)."""

    max_iters: int = 100
    damping: float = 0.02
    max_step: float = 0.3
    pos_tol: float = 2e-4
    rot_tol: float = 2e-3
    orientation_weight: float = 0.3

    def __post_init__(self) -> None:
        if self.max_iters < 1:
            raise ValueError(f"IKConfig.max_iters={self.max_iters}: must be >= 1")
        for key in ("damping", "max_step", "pos_tol", "rot_tol", "orientation_weight"):
            value = getattr(self, key)
            if not (np.isfinite(value) and value >= 0) or (key in ("max_step", "pos_tol", "rot_tol") and value == 0):
                raise ValueError(f"IKConfig.{key}={value!r}: must be a finite number > 0 (>= 0 for damping, weight)")


def rotation_error(r_goal: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Axis-angle vector (3,) of r_goal · rᵀ (the rotation still to go, in the common frame)."""
    m = r_goal @ r.T
    axis = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])  # 2 sin(angle) * unit axis
    s = float(np.linalg.norm(axis))
    angle = float(np.arctan2(0.5 * s, 0.5 * (np.trace(m) - 1.0)))  # accurate at small angles too
    if s < 1e-12:
        if angle < 1.0:
            return np.zeros(3)
        b = (m + np.eye(3)) / 2.0  # angle ~ pi: the axis from the symmetric part
        k = int(np.argmax(np.diag(b)))
        axis = b[:, k] / np.linalg.norm(b[:, k])
        return angle * axis
    return angle * axis / s


class ArmKinematics:
    """The right arm's serial chain from `base_link` to `tip_link`, limits from the strict URDF loader."""

    def __init__(self, urdf_path: str | Path = DEFAULT_URDF, base_link: str = "torso_link", tip_link: str = "r_tcp",
                 config: IKConfig | None = None) -> None:
        text = plain_urdf_text(urdf_path)
        spec = load_robot_spec(urdf_path)
        self.base_link, self.tip_link = base_link, tip_link
        self.config = config or IKConfig()
        self._chain = pk.build_serial_chain_from_urdf(text, tip_link, base_link).to(dtype=torch.float64)
        names = tuple(self._chain.get_joint_parameter_names())
        if names != ARM_JOINTS:
            raise ValueError(f"chain {base_link} -> {tip_link} has joints {names}, expected {ARM_JOINTS}")
        self._base_chain = pk.build_serial_chain_from_urdf(text, base_link, "odom").to(dtype=torch.float64)
        base_names = tuple(self._base_chain.get_joint_parameter_names())
        if base_names != BASE_JOINTS:
            raise ValueError(f"chain odom -> {base_link} has joints {base_names}, expected {BASE_JOINTS}")
        self.lower = spec.lower[ARM].copy()
        self.upper = spec.upper[ARM].copy()

    # ------------------------------------------------------------------ kinematics
    def fk(self, q7: np.ndarray) -> np.ndarray:
        """(4, 4) pose of the tip in the chain base frame."""
        with torch.no_grad():
            m = self._chain.forward_kinematics(torch.as_tensor(self._q(q7))).get_matrix()
        return m[0].numpy().copy()

    def jacobian(self, q7: np.ndarray) -> np.ndarray:
        """(6, 7) geometric Jacobian at the tip, expressed in the chain base frame (linear rows first)."""
        return self._jacobian_and_pose(self._q(q7))[0]

    def chain_base_in_world(self, motor: np.ndarray) -> np.ndarray:
        """(4, 4) world pose of the chain base link for a 13-D motor vector (uses base x, y, yaw, lift)."""
        m = np.asarray(motor, dtype=np.float64)
        if m.shape != (len(MOTOR_NAMES),):
            raise ValueError(f"motor must be ({len(MOTOR_NAMES)},), got {m.shape}")
        with torch.no_grad():
            t = self._base_chain.forward_kinematics(torch.as_tensor(m[BASE_AND_LIFT].reshape(1, 4))).get_matrix()
        return t[0].numpy().copy()

    def world_to_chain(self, target_world: np.ndarray, motor: np.ndarray) -> np.ndarray:
        """Express a world-frame (4, 4) pose in the chain base frame, given the robot's 13-D state."""
        return np.linalg.solve(self.chain_base_in_world(motor), np.asarray(target_world, dtype=np.float64))

    def chain_to_world(self, pose_chain: np.ndarray, motor: np.ndarray) -> np.ndarray:
        """Inverse of `world_to_chain`."""
        return self.chain_base_in_world(motor) @ np.asarray(pose_chain, dtype=np.float64)

    # ------------------------------------------------------------------ inverse kinematics
    def ik(self, target: np.ndarray, q_init: np.ndarray, config: IKConfig | None = None
           ) -> tuple[np.ndarray, bool, float, float]:
        """Damped least squares towards `target` (4, 4) in the chain base frame, from `q_init` (7,).

        Returns (q7, converged, pos_err [m], rot_err [rad]) for the best iterate found; q7 within limits.
        """
        cfg = config or self.config
        goal = np.asarray(target, dtype=np.float64)
        if goal.shape != (4, 4) or not np.all(np.isfinite(goal)):
            raise ValueError(f"IK target must be a finite (4, 4) pose, got shape {goal.shape}")
        q = np.clip(self._q(q_init)[0], self.lower, self.upper)
        use_rot = cfg.orientation_weight > 0
        w = np.array([1.0, 1.0, 1.0] + [cfg.orientation_weight] * 3)
        rows = slice(0, 6) if use_rot else slice(0, 3)
        best = (np.inf, q.copy(), np.inf, np.inf)
        lam2 = cfg.damping ** 2
        for _ in range(cfg.max_iters):
            jac, pose = self._jacobian_and_pose(q.reshape(1, 7))
            e_pos = goal[:3, 3] - pose[:3, 3]
            e_rot = rotation_error(goal[:3, :3], pose[:3, :3])
            pos_err, rot_err = float(np.linalg.norm(e_pos)), float(np.linalg.norm(e_rot))
            score = pos_err + (cfg.orientation_weight * rot_err if use_rot else 0.0)
            if score < best[0]:
                best = (score, q.copy(), pos_err, rot_err)
            if pos_err <= cfg.pos_tol and (not use_rot or rot_err <= cfg.rot_tol):
                return q.copy(), True, pos_err, rot_err
            err = (np.concatenate([e_pos, e_rot]) * w)[rows]
            jw = (jac * w[:, None])[rows]
            free = np.ones(7, dtype=bool)
            for _ in range(3):  # active set: joints pinned at a limit and pushed outward leave the solve
                jf = jw * free
                dq = jf.T @ np.linalg.solve(jf @ jf.T + lam2 * np.eye(jf.shape[0]), err)
                pinned = free & (((q <= self.lower) & (dq < 0)) | ((q >= self.upper) & (dq > 0)))
                if not pinned.any():
                    break
                free &= ~pinned
            peak = np.max(np.abs(dq))
            if peak > cfg.max_step:
                dq *= cfg.max_step / peak
            q = np.clip(q + dq, self.lower, self.upper)
        _, q_best, pos_err, rot_err = best
        ok = pos_err <= cfg.pos_tol and (not use_rot or rot_err <= cfg.rot_tol)
        return q_best, ok, pos_err, rot_err

    # ------------------------------------------------------------------ internals
    @staticmethod
    def _q(q7: np.ndarray) -> np.ndarray:
        q = np.asarray(q7, dtype=np.float64)
        if q.shape != (7,):
            raise ValueError(f"q7 must be (7,) arm joint angles r_j1..r_j7, got shape {q.shape}")
        return q.reshape(1, 7)

    def _jacobian_and_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        with torch.no_grad():
            jac, pose = self._chain.jacobian(torch.as_tensor(q), ret_eef_pose=True)
        return jac[0].numpy().copy(), pose[0].numpy().copy()
