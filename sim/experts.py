"""Shared toolkit of the scripted experts: min-jerk trajectories, poses, IK to 13-D targets (ExpertContext).
The phases and the Policy base they make up live in sim/phases.py.

Every task's expert is a `PhaseExpert`: an ordered list of phases (drive, approach, grasp, act, ...),
each planned when it STARTS from the privileged state of that moment (object poses read from the
client), so the expert reacts to where things actually are. Each call of `step(obs)` returns the
next 13-D target (robot_hal.loop.PolicyAction); the loop sends it through safety and the servo like
any learned policy's target.

    class MyExpert(PhaseExpert):
        def phases(self):                       # called at every reset(); closures read the world later
            return [
                JointMove("drive", lambda ctx, q: with_base(q, (0.0, q[BASE_Y], 0.0)), speed=0.5),
                CartesianMove("descend", lambda ctx, q: translated(ctx.tcp_pose(q), dz=-0.05), speed=0.1),
                GripperMove("close", 0.002),
                WaitUntil("grip", lambda ctx: assist.attached is not None, max_steps=5),
                Hold("rest", 3),
            ]
    expert = MyExpert(ExpertContext(world.robot))   # robot_hal.loop.Policy: reset(), step(obs)

Pieces: min-jerk timing (`min_jerk`, `steps_for`, `joint_path`); poses (`pose`, `grasp_rotation`,
`body_pose`, `translated`, `heading`); `ExpertContext` (robot facts; `tcp_pose(q)` forward kinematics;
`ik(tcp_world, q)` -> 13-D target; `ik_best(candidates, q)` the soonest-reached of several grasp
poses; `ik_pregrasp(candidates, q, dz)` straight above the best of them; the arm's redundancy keeps
goal solutions clear of joint limits: `avoid_limits`; with a task reference `posture`, goals are
solved from that posture and pulled towards it instead: `toward_posture`); phases (`JointMove`, `GripperMove`,
`CartesianMove`, `Hold`, `WaitUntil`, or any `Phase` subclass); `PhaseExpert`.

Conventions (world frame, metres, radians; motor vectors (13,) in robot_hal.interface order):
  * A phase starts from `q`, the LAST TARGET the expert sent (the measured motor vector before the
    first one), so consecutive phases join without jumps; the base part of `q` (indices 9..12) is
    the base the arm's IK is solved for.
  * Timing: min-jerk profiles s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ whose peak rate (1.875·Δ/T) stays at or below
    `speed` × max_velocity of every DoF (`speed` a fraction in (0, 1]), or for Cartesian moves at or
    below `speed` m/s of the TCP (and `angular_speed` rad/s); the robot's per-period step limit is
    max_velocity × control_period, so targets are never clipped by safety.
  * TCP poses are (4, 4) homogeneous matrices of the `r_tcp` frame in the world: its z axis is the
    approach direction (out of the palm between the fingers), its y axis the fingers' closing axis.
    `grasp_rotation(yaw, tilt)` builds the usual one: closing axis horizontal, approach straight down
    (tilt 0) or tilted by `tilt` rad towards the TCP x axis.
  * Fingers: opening per finger [m], 0 (closed) .. 0.04 (open), both fingers always equal.
The step info of every target is {"phase": name, "phase_index": i, "ik_failures": n} (n counts the
IK solves — goals and waypoints — that did not converge since reset; a sound expert keeps it 0).
Everything is deterministic: no randomness at all (seeded variety lives in the task's objects).

One way per task (`ExpertContext(robot, posture=q7)`): a 7-joint arm reaches a grasp pose in a
continuum of configurations, and IK warm-started at whatever the arm holds now, plus "the soonest
reached of two mirror grasps", lets a few millimetres of scene jitter flip the arm to a mirror
branch (take_kettle's demonstrations took three, docs/datasets.md). With a reference posture
every goal (`ik_best`, `ik_pregrasp`) is solved warm-started at that fixed posture, its null space
then pulls the joints towards it (`toward_posture`), and of several grasp candidates the one whose
solution lies nearest the posture wins: the same rule for every scene, so the goal configuration
is a continuous function of the object pose. Waypoints of Cartesian moves stay warm-started at the
previous waypoint (they follow the path).
"""
from __future__ import annotations

import math
from functools import lru_cache
from typing import Sequence

import numpy as np

from robot_hal.interface import ARM, BASE_AND_LIFT, FINGERS
from sim.kinematics import ArmKinematics, IKConfig

FINGER_OPEN = 0.04  # m, per finger
#: Fraction of max_velocity a planned joint-space move peaks at (leaves room for the servo's lag).
DEFAULT_SPEED = 0.5
#: IK used for waypoints: warm-started, so a few iterations usually converge.
WAYPOINT_IK = IKConfig(max_iters=60)
#: Null-space iterations away from the joint limits: for goal poses, and per waypoint of a Cartesian move.
GOAL_REFINE, WAYPOINT_REFINE = 30, 2
#: Null-space iterations towards a task's reference posture, for goal poses (ExpertContext.ik_goal).
POSTURE_REFINE = 30
#: avoid_limits stops once every joint is at least this far [fraction of its half-range] from a limit.
LIMIT_CLEARANCE = 0.35


# ---------------------------------------------------------------------- min-jerk profiles
def min_jerk(tau: np.ndarray) -> np.ndarray:
    """s(τ) = 10τ³ − 15τ⁴ + 6τ⁵, τ in [0, 1] (clipped): 0 → 1, zero rate and acceleration at both ends."""
    t = np.clip(np.asarray(tau, dtype=np.float64), 0.0, 1.0)
    return t * t * t * (10.0 + t * (-15.0 + 6.0 * t))


def min_jerk_fractions(steps: int) -> np.ndarray:
    """(steps,) s at τ = k/steps for k = 1..steps (the start excluded, the goal = 1 included)."""
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    return min_jerk(np.arange(1, steps + 1, dtype=np.float64) / steps)


def steps_for(delta: np.ndarray, max_rate_per_step: np.ndarray, min_steps: int = 1) -> int:
    """Control steps a min-jerk move of `delta` (D,) needs so its peak step stays <= max_rate_per_step (D,)."""
    d = np.abs(np.asarray(delta, dtype=np.float64))
    r = np.asarray(max_rate_per_step, dtype=np.float64)
    need = np.where(d > 0, 1.875 * d / np.maximum(r, 1e-12), 0.0)
    return max(int(min_steps), int(math.ceil(float(need.max(initial=0.0)) - 1e-9)))


def joint_path(start: np.ndarray, goal: np.ndarray, steps: int) -> np.ndarray:
    """(steps, D) min-jerk interpolation from `start` (excluded) to `goal` (included)."""
    start = np.asarray(start, dtype=np.float64)
    goal = np.asarray(goal, dtype=np.float64)
    return start[None, :] + min_jerk_fractions(steps)[:, None] * (goal - start)[None, :]


# ---------------------------------------------------------------------- poses
def pose(position: Sequence[float], rotation: np.ndarray | None = None) -> np.ndarray:
    """(4, 4) homogeneous pose from a position (3,) and a rotation matrix (3, 3) (identity when None)."""
    t = np.eye(4)
    t[:3, 3] = np.asarray(position, dtype=np.float64)
    if rotation is not None:
        t[:3, :3] = np.asarray(rotation, dtype=np.float64)
    return t


def rotation_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def grasp_rotation(yaw: float, tilt: float = 0.0) -> np.ndarray:
    """(3, 3) TCP orientation: x horizontal at heading `yaw`, closing axis y = z_down × x (horizontal),
    approach z straight down, then tilted by `tilt` rad about y (towards +x for tilt > 0)."""
    x0 = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    down = np.array([0.0, 0.0, -1.0])
    y = np.cross(down, x0)
    z = math.cos(tilt) * down + math.sin(tilt) * x0
    x = np.cross(y, z)
    return np.column_stack([x, y, z])


def top_down_grasps(body: np.ndarray, point: Sequence[float]) -> list[np.ndarray]:
    """TCP poses (4, 4) pinching `point` (in the frame of the body pose `body`, (4, 4)) from straight
    above, for both mirror yaws across the body's heading (ik_best then picks the sooner reached)."""
    at = body @ pose(point)
    yaw = heading(body[:3, :3])
    return [pose(at[:3, 3], grasp_rotation(yaw + k * math.pi)) for k in (0, 1)]


def quat_to_matrix(quat_xyzw: Sequence[float]) -> np.ndarray:
    """(3, 3) rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in quat_xyzw)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def body_pose(client, body: int, link: int = -1) -> np.ndarray:
    """(4, 4) world pose of a body's base (link -1: its centre-of-mass frame, which the project's object
    URDFs put at the link origin) or of a link's URDF frame."""
    if link < 0:
        p, q = client.getBasePositionAndOrientation(body)
    else:
        st = client.getLinkState(body, link, computeForwardKinematics=True)
        p, q = st[4], st[5]
    return pose(p, quat_to_matrix(q))


def heading(rotation: np.ndarray) -> float:
    """Yaw [rad] of a rotation's x axis projected on the horizontal plane."""
    return math.atan2(float(rotation[1, 0]), float(rotation[0, 0]))


def wrap_angle(a: float) -> float:
    """a wrapped into [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def translated(t: np.ndarray, dx: float = 0.0, dy: float = 0.0, dz: float = 0.0) -> np.ndarray:
    """A copy of pose `t` moved by (dx, dy, dz) in the WORLD frame."""
    out = np.array(t, dtype=np.float64)
    out[:3, 3] += (dx, dy, dz)
    return out


def with_base(q: np.ndarray, base: Sequence[float]) -> np.ndarray:
    """A copy of motor vector `q` with base (x, y, yaw) or (x, y, yaw, lift) replaced."""
    out = np.array(q, dtype=np.float64)
    b = np.asarray(base, dtype=np.float64)
    out[BASE_AND_LIFT.start:BASE_AND_LIFT.start + len(b)] = b
    return out


def with_fingers(q: np.ndarray, opening: float) -> np.ndarray:
    """A copy of motor vector `q` with both fingers at `opening` [m]."""
    out = np.array(q, dtype=np.float64)
    out[FINGERS] = opening
    return out


# ---------------------------------------------------------------------- context: robot facts + IK
def avoid_limits(kin: ArmKinematics, goal_chain: np.ndarray, q7: np.ndarray, iters: int, max_step: float
                 ) -> tuple[np.ndarray, bool]:
    """Use the arm's redundancy (7 joints, 6-D pose) to move away from joint limits while the tip stays
    on `goal_chain` (4, 4, chain base frame). Cost: sum(d_i^8), d_i = the joint's offset from mid-range
    as a fraction of its half-range (so the joint nearest a limit dominates). Each iteration steps along
    the Jacobian's null space down the cost's gradient (at most `max_step` rad per joint), re-solves IK
    on the goal from there and keeps the result only if it converged and lowered the cost (else the
    step is halved, up to 3 times). Stops early once every |d_i| <= 1 - LIMIT_CLEARANCE.
    Returns (q7, True): q7 is the input or a converged iterate with a lower cost."""
    mid = (kin.lower + kin.upper) / 2.0
    half = (kin.upper - kin.lower) / 2.0
    fix = IKConfig(max_iters=20)
    q = np.asarray(q7, dtype=np.float64).copy()

    def cost(x: np.ndarray) -> float:
        return float(np.sum(((x - mid) / half) ** 8))

    c = cost(q)
    for _ in range(iters):
        d = (q - mid) / half
        if np.max(np.abs(d)) <= 1.0 - LIMIT_CLEARANCE:
            break
        jac = kin.jacobian(q)
        null = np.eye(7) - np.linalg.pinv(jac) @ jac
        dq = null @ (-(d ** 7) / half)
        peak = float(np.max(np.abs(dq)))
        if peak < 1e-9:
            break
        step = dq * (max_step / peak)
        for _ in range(4):
            trial, ok, _, _ = kin.ik(goal_chain, np.clip(q + step, kin.lower, kin.upper), fix)
            if ok and cost(trial) < c:
                q, c = trial, cost(trial)
                break
            step = step / 2.0
        else:
            break
    return q, True


def toward_posture(kin: ArmKinematics, goal_chain: np.ndarray, q7: np.ndarray, posture: np.ndarray, iters: int,
                   max_step: float) -> np.ndarray:
    """Move the arm's null space towards the reference `posture` (7,) while the tip stays on
    `goal_chain` (4, 4, chain base frame). Cost: sum(d_i²), d_i = (q_i − posture_i) / half-range_i.
    Each iteration steps along the null-space projection of the cost's gradient (at most `max_step`
    rad per joint), re-solves IK on the goal from there and keeps the result only if it converged and
    lowered the cost (else the step is halved, up to 3 times). Returns q7 (the input, or a converged
    iterate with a lower cost)."""
    half = (kin.upper - kin.lower) / 2.0
    fix = IKConfig(max_iters=20)
    q = np.asarray(q7, dtype=np.float64).copy()
    ref = np.asarray(posture, dtype=np.float64)

    def cost(x: np.ndarray) -> float:
        return float(np.sum(((x - ref) / half) ** 2))

    c = cost(q)
    for _ in range(iters):
        jac = kin.jacobian(q)
        null = np.eye(7) - np.linalg.pinv(jac) @ jac
        dq = null @ (-(q - ref) / half ** 2)
        peak = float(np.max(np.abs(dq)))
        if peak < 1e-6:
            break
        step = dq * min(1.0, max_step / peak)
        for _ in range(4):
            trial, ok, _, _ = kin.ik(goal_chain, np.clip(q + step, kin.lower, kin.upper), fix)
            if ok and cost(trial) < c - 1e-9:
                q, c = trial, cost(trial)
                break
            step = step / 2.0
        else:
            break
    return q


@lru_cache(maxsize=1)
def shared_kinematics() -> ArmKinematics:
    """One ArmKinematics per process (building the chain costs ~0.3 s; it holds no episode state)."""
    return ArmKinematics()


class ExpertContext:
    """What phases plan with: the robot (its client, spec, control period) and the arm's IK.

    max_step: (13,) the per-period step limit max_velocity × control_period.
    posture: (7,) the task's reference arm posture, or None (see the module docstring, "One way"):
    goals are then solved from it and pulled towards it, and grasp candidates ranked by the distance
    of their solution to it.
    """

    def __init__(self, robot, kinematics: ArmKinematics | None = None, posture: Sequence[float] | None = None) -> None:
        self.robot = robot
        self.client = robot.client
        self.spec = robot.spec
        self.dt = float(robot.control_period)
        self.kin = kinematics or shared_kinematics()
        self.max_step = self.spec.max_velocity * self.dt
        self.lower = self.spec.lower
        self.upper = self.spec.upper
        self.ik_failures = 0
        self.posture = None
        if posture is not None:
            ref = np.asarray(posture, dtype=np.float64)
            if ref.shape != (7,) or not np.all(np.isfinite(ref)):
                raise ValueError(f"posture must be 7 finite arm joint angles, got {posture!r}")
            if np.any(ref < self.lower[ARM]) or np.any(ref > self.upper[ARM]):
                raise ValueError(f"posture {ref.tolist()} is outside the arm's joint limits")
            self.posture = ref

    def tcp_pose(self, q: np.ndarray) -> np.ndarray:
        """(4, 4) world pose of r_tcp for motor vector `q` (13,) (forward kinematics, not the sim)."""
        return self.kin.chain_to_world(self.kin.fk(np.asarray(q)[ARM]), q)

    def ik(self, tcp_world: np.ndarray, q: np.ndarray, config: IKConfig | None = None, refine: int = 0,
           refine_step: float = 0.1, count: bool = False) -> tuple[np.ndarray, bool]:
        """Motor vector (13,) = `q` with the arm joints solved (warm-started at q's arm) so r_tcp reaches
        `tcp_world` (4, 4), for q's base; and whether IK converged (when not: the best-effort solution,
        added to `ik_failures` only when count=True; callers count their own failures otherwise).
        `refine` > 0 then runs up to that many null-space iterations (`avoid_limits`) that move the
        joints away from their limits while the TCP stays on the pose (each joint moving at most
        `refine_step` rad per iteration)."""
        goal = self.kin.world_to_chain(tcp_world, q)
        q7, ok, _, _ = self.kin.ik(goal, np.asarray(q)[ARM], config or self.kin.config)
        if ok and refine > 0:
            q7, ok = avoid_limits(self.kin, goal, q7, refine, refine_step)
        return self._motor(q, q7, ok, count)

    def ik_goal(self, tcp_world: np.ndarray, q: np.ndarray, count: bool = False) -> tuple[np.ndarray, bool]:
        """A goal configuration for `tcp_world` at q's base: without a posture `ik(..., refine=GOAL_REFINE)`
        (warm-started at q); with one, solved from the posture and pulled towards it, so the result does
        not depend on the arm's current configuration (module docstring, "One way")."""
        if self.posture is None:
            return self.ik(tcp_world, q, refine=GOAL_REFINE, count=count)
        goal = self.kin.world_to_chain(tcp_world, q)
        q7, ok, _, _ = self.kin.ik(goal, self.posture, self.kin.config)
        if ok:
            q7 = toward_posture(self.kin, goal, q7, self.posture, POSTURE_REFINE, 0.2)
        return self._motor(q, q7, ok, count)

    def _motor(self, q: np.ndarray, q7: np.ndarray, ok: bool, count: bool) -> tuple[np.ndarray, bool]:
        if not ok and count:
            self.ik_failures += 1
        out = np.array(q, dtype=np.float64)
        out[ARM] = q7
        return out, bool(ok)

    def ik_best(self, candidates: Sequence[np.ndarray], q: np.ndarray, margin: float = 0.05
                ) -> tuple[np.ndarray, int]:
        """Solve IK for each candidate TCP pose (4, 4) (each warm-started at q) and return the solution
        reached soonest from q (smallest max over joints of |Δq| / max_velocity) among those that converged
        with every arm joint at least `margin` rad inside its limits, and its index. When none qualifies:
        the best-effort solution of the first candidate and index -1 (counted in `ik_failures`).
        With a posture: each solved from the posture, and the one nearest it wins (one rule for every scene)."""
        best: tuple[float, np.ndarray, int] | None = None
        fallback = None
        vmax = self.spec.max_velocity[ARM]
        half = (self.upper[ARM] - self.lower[ARM]) / 2.0
        for i, cand in enumerate(candidates):
            sol, ok = self.ik_goal(cand, q)
            if fallback is None:
                fallback = sol
            inside = np.all(sol[ARM] >= self.lower[ARM] + margin) and np.all(sol[ARM] <= self.upper[ARM] - margin)
            if ok and inside:
                if self.posture is None:
                    cost = float(np.max(np.abs(sol[ARM] - np.asarray(q)[ARM]) / vmax))
                else:
                    cost = float(np.sum(((sol[ARM] - self.posture) / half) ** 2))
                if best is None or cost < best[0]:
                    best = (cost, sol, i)
        if best is None:
            self.ik_failures += 1
            return fallback, -1
        return best[1], best[2]

    def ik_pregrasp(self, candidates: Sequence[np.ndarray], q: np.ndarray, dz: float) -> np.ndarray:
        """Motor vector (13,) with the TCP `dz` m straight above the grasp candidate `ik_best` picks from
        q (solved warm-started at that grasp solution, so descending from it is a short move)."""
        grasp, _ = self.ik_best(candidates, q)
        above = translated(self.tcp_pose(grasp), dz=dz)
        if self.posture is None:
            return self.ik(above, grasp, refine=GOAL_REFINE, count=True)[0]
        return self.ik_goal(above, grasp, count=True)[0]

    def step_rate(self, speed: float) -> np.ndarray:
        """(13,) the largest per-step change a move at `speed` × max_velocity makes."""
        return self.max_step * float(speed)


# ---------------------------------------------------------------------- phases
