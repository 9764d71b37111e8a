"""retrieve_clothing: take a cloth out of a laundry basket (deformable-object task).

Scene: `urdf/objects/basket.urdf` (an open box, rim 0.10 m high) on the table and in it a square cloth
(`CLOTH_SIZE` m a side, a `CLOTH_GRID`×`CLOTH_GRID` node mass-spring PyBullet soft body, written as an
.obj grid by `write_cloth_obj`). The cloth is dropped into the basket with a random tilt and let settle
during `build()` (the robot waits at its start pose meanwhile), so its folds differ per seed. The
basket's (x, y, yaw) are jittered around `NOMINAL_OFFSET` from the table centre (±config.position_jitter m,
±config.yaw_jitter rad); basket and cloth are scaled by `config.size_scale`.

Deformable world: PyBullet simulates a soft body against the robot's (multi-body) fingers and the
dynamic basket only in a world created with `resetSimulation(RESET_USE_DEFORMABLE_WORLD)`, which
must happen before anything is loaded into the client. The class attribute
`needs_deformable_world = True` asks `sim.world.World` to do so; `build()` refuses to run in any other
world (unless it says `deformable_world = True`) instead of silently mis-simulating the cloth.

Cloth grip (twin physics, `ClothGrip`, a hook in `robot.step_hooks`, the same for every policy):
PyBullet cannot hold cloth by friction between two box fingers, so a pinch is modelled by anchors.
Each physics substep, when the gripper *closes* — both finger openings drop below
`GRIP_CLOSED_OPENING` after having been above `GRIP_OPEN_OPENING` — and the cloth's surface passes
within `GRIP_SURFACE_DISTANCE` of the pinch point (between the lower halves of the finger pads, just
past the fingertips at most), the three nodes of the nearest cloth triangle are anchored to the hand link
(`createSoftBodyAnchor`, each keeping its offset of that moment). The test is against the cloth's
triangles, not its nodes, so it does not depend on the mesh resolution. Closing with no cloth there
grips nothing, and a gripper that closed on air stays empty until it opens again. The anchors are
removed (`removeConstraint`) as soon as either finger opens beyond `GRIP_OPEN_OPENING`, or when the
robot is reset.

Stages (the paper's two-stage criteria, from privileged state; `update()` once per control step):
    grasp — latched: the cloth is held (at least one node anchored in the closed gripper).
    take  — current state: the cloth is out of the basket: its centroid (x, y) lies outside the
            basket's outer footprint and at most `TAKE_MAX_INSIDE` of its nodes are inside the
            basket's interior volume (inner footprint, below the rim).

The expert (`RetrieveClothingExpert`): drive, pre-grasp above a fold of the cloth (the highest node
near the cloth's centroid, observed when the phase starts), descend with the gripper pointing down
(its fingertips pressing on the basket's floor), pinch, lift clear of the rim, carry it out to the robot's right beside the basket and hold it there.
The working base pose is planned from the grasp point (a fixed place in the base frame), so the robot
drives there from any start (lateral offset, start distance).
"""
from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path
from typing import ClassVar

import numpy as np
import pybullet

from sim.experts import ExpertContext, grasp_rotation, pose, translated, with_base, with_fingers
from sim.phases import CartesianMove, GripperMove, Hold, JointMove, PhaseExpert
from sim.tasks.base import Task, register

OBJECT_DIR = Path(__file__).resolve().parents[2] / "urdf" / "objects"
BASKET_URDF = OBJECT_DIR / "basket.urdf"

NOMINAL_OFFSET = (-0.06, -0.08)  # m, basket footprint centre relative to the table-top centre (x, y)
BASKET_OUTER_HALF = 0.20  # m (size_scale 1), half the basket's outer side
BASKET_INNER_HALF = 0.188  # m, half the inner side
BASKET_RIM = 0.10  # m, rim height above the basket's bottom

CLOTH_SIZE = 0.25  # m, side of the square cloth (size_scale 1)
CLOTH_GRID = 5  # nodes per side (CLOTH_GRID² = 25 nodes: ~0.2-0.4 ms per physics substep)
CLOTH_MASS = 0.1  # kg
CLOTH_DROP_HEIGHT = 0.12  # m above the basket's bottom where the cloth's centre starts
CLOTH_TILT = 1.0  # rad, half-width of the random roll/pitch of the dropped cloth (makes folds)
CLOTH_SETTLE_STEPS = 240  # physics substeps (1 s) of settling in build()
CLOTH_PARAMS = dict(  # mass-spring cloth; soft enough to fold, stiff enough not to stretch much when lifted;
    # face contact: the fingers and the basket collide with the cloth's triangles, not only its nodes
    useMassSpring=1, useBendingSprings=1, useNeoHookean=0, springElasticStiffness=60.0,
    springDampingStiffness=0.2, springBendingStiffness=1.0, frictionCoeff=0.6, useFaceContact=1,
    useSelfCollision=0, collisionMargin=0.004,
)

GRIP_OPEN_OPENING = 0.015  # m per finger: above this the gripper counts as open (releases; re-arms)
GRIP_CLOSED_OPENING = 0.010  # m per finger: below this (both) the gripper counts as closed (pinches)
GRIP_SURFACE_DISTANCE = 0.018  # m, the cloth surface this close to the pinch point is between the fingers
GRIP_PINCH_DEPTH = 0.012  # m, pinch point = TCP + this along the gripper axis (toward the fingertips)
GRIP_HAND_LINK = "r_link7"  # the anchors' link (a link with a collision shape, as PyBullet requires)

TAKE_MAX_INSIDE = 0.1  # fraction of cloth nodes allowed inside the basket for "take"


def cloth_obj_text(grid: int = CLOTH_GRID, size: float = CLOTH_SIZE) -> str:
    """A flat square cloth mesh as Wavefront .obj text: grid × grid vertices in the z = 0 plane, centred,
    row-major (x fastest), two triangles per cell (`cloth_triangles`)."""
    if grid < 2 or not size > 0:
        raise ValueError(f"cloth grid must be >= 2 and size > 0, got grid={grid}, size={size}")
    xs = np.linspace(-size / 2, size / 2, grid)
    lines = [f"# cloth {grid}x{grid} nodes, {size} m square (sim.tasks.retrieve_clothing)"]
    lines += [f"v {xs[i]:.6f} {xs[j]:.6f} 0" for j in range(grid) for i in range(grid)]
    lines += [f"vt {i / (grid - 1):.6f} {j / (grid - 1):.6f}" for j in range(grid) for i in range(grid)]
    lines += ["f " + " ".join(f"{i + 1}/{i + 1}" for i in t) for t in cloth_triangles(grid)]
    return "\n".join(lines) + "\n"


def write_cloth_obj(path: str | Path, grid: int = CLOTH_GRID, size: float = CLOTH_SIZE) -> Path:
    """Write `cloth_obj_text(grid, size)` to `path` atomically (tmp + os.replace). Returns the path."""
    text = cloth_obj_text(grid, size)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


def cloth_triangles(grid: int) -> np.ndarray:
    """(2 (grid-1)², 3) node indices (0-based, row-major vertex order as written) of the cloth's triangles.
    PyBullet keeps the .obj vertex order for the soft body's simulation nodes."""
    out = []
    for j in range(grid - 1):
        for i in range(grid - 1):
            a, b, c, d = j * grid + i, j * grid + i + 1, (j + 1) * grid + i + 1, (j + 1) * grid + i
            out += [(a, b, c), (a, c, d)]
    return np.array(out, dtype=np.int64).reshape(-1, 3)


def point_triangle_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(M,) distances [m] from point p (3,) to the triangles with corners a, b, c (M, 3) each."""
    def segment(u, v):
        e = v - u
        t = np.clip(np.einsum("ij,ij->i", p - u, e) / np.maximum(np.einsum("ij,ij->i", e, e), 1e-18), 0.0, 1.0)
        return np.linalg.norm(p - (u + t[:, None] * e), axis=1)

    n = np.cross(b - a, c - a)
    nn = np.einsum("ij,ij->i", n, n)
    h = np.einsum("ij,ij->i", p - a, n) / np.maximum(nn, 1e-18)
    q = p - h[:, None] * n  # p projected on each triangle's plane
    inside = nn > 1e-18
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("ij,ij->i", np.cross(v - u, q - u), n) >= 0.0
    edges = np.minimum(np.minimum(segment(a, b), segment(b, c)), segment(c, a))
    return np.where(inside, np.abs(h) * np.sqrt(nn), edges)


def _cloth_obj(grid: int, size: float) -> Path:
    """The cloth mesh file for (grid, size) in the temp folder, (re)written unless it already holds exactly
    this text (shared by processes; atomic writes keep readers from seeing a partial file)."""
    path = Path(tempfile.gettempdir()) / "sim_cloth" / f"cloth_{grid}x{grid}_{size:.4f}.obj"
    try:
        if path.read_text() == cloth_obj_text(grid, size):
            return path
    except OSError:
        pass
    return write_cloth_obj(path, grid, size)


class ClothGrip:
    """The cloth-pinch step hook (see the module docstring): anchors cloth nodes to the closing gripper."""

    def __init__(self, robot, cloth_id: int, triangles: np.ndarray, scale: float = 1.0) -> None:
        self.robot = robot
        self.triangles = np.asarray(triangles, dtype=np.int64)  # (M, 3) node indices
        self.client = robot.client
        self.cloth_id = cloth_id
        self.scale = float(scale)
        self._hand = robot.link_index(GRIP_HAND_LINK)
        self._fingers = (robot.joint_indices["r_finger_l"], robot.joint_indices["r_finger_r"])
        self.anchors: list[int] = []  # constraint ids
        self.nodes: list[int] = []  # anchored node indices
        self._armed = False
        self._last_time = -1.0
        self.n_grips = 0  # how many pinches caught cloth (diagnostics)

    def install(self) -> "ClothGrip":
        self.robot.step_hooks.append(self.step)
        return self

    @property
    def holding(self) -> bool:
        return bool(self.anchors)

    def openings(self) -> tuple[float, float]:
        s = self.client.getJointStates(self.robot.body_id, list(self._fingers))
        return float(s[0][0]), float(s[1][0])

    def pinch_point(self) -> np.ndarray:
        """(3,) world point between the lower halves of the finger pads."""
        pos, quat = self.robot.link_pose("r_tcp")
        axis = np.array(self.client.getMatrixFromQuaternion(quat)).reshape(3, 3)[:, 2]
        return pos + GRIP_PINCH_DEPTH * axis

    def release(self) -> None:
        for cid in self.anchors:
            self.client.removeConstraint(cid)
        self.anchors, self.nodes = [], []

    def step(self) -> None:
        now = float(self.robot.sim_time)
        if now < self._last_time:  # robot.reset(): start over
            self.release()
            self._armed = False
        self._last_time = now
        left, right = self.openings()
        if max(left, right) > GRIP_OPEN_OPENING:
            self.release()
            self._armed = True
        elif self._armed and left < GRIP_CLOSED_OPENING and right < GRIP_CLOSED_OPENING:
            self._armed = False
            self._pinch()

    def _pinch(self) -> None:
        nodes = cloth_nodes(self.client, self.cloth_id)
        tri = self.triangles
        d = point_triangle_distance(self.pinch_point(), nodes[tri[:, 0]], nodes[tri[:, 1]], nodes[tri[:, 2]])
        k = int(np.argmin(d))
        near = [int(i) for i in tri[k]] if d[k] <= GRIP_SURFACE_DISTANCE * self.scale else []
        for i in near:
            self.anchors.append(self.client.createSoftBodyAnchor(self.cloth_id, i, self.robot.body_id, self._hand))
        self.nodes = near
        self.n_grips += bool(near)


def _is_deformable(world) -> bool:
    """Whether `world`'s client is a deformable world: its `deformable_world` flag when it has one, else
    whether it is a sim.world.World (which creates one for every task with needs_deformable_world)."""
    flag = getattr(world, "deformable_world", None)
    if flag is not None:
        return bool(flag)
    from sim.world import World  # here, not at import: sim.world imports the task registry

    return isinstance(world, World)


def cloth_nodes(client, cloth_id: int) -> np.ndarray:
    """(N, 3) world positions of the cloth's simulation nodes [m]."""
    return np.array(client.getMeshData(cloth_id, flags=pybullet.MESH_DATA_SIMULATION_MESH)[1], dtype=np.float64)


@register
class RetrieveClothing(Task):
    name = "retrieve_clothing"
    stage_names = ("grasp", "take")
    latched_stages = ("grasp",)
    target_body_attr = "basket_id"
    needs_deformable_world: ClassVar[bool] = True

    def build(self) -> None:
        if not _is_deformable(self.world):
            raise RuntimeError(
                "retrieve_clothing needs a deformable world: the client must be reset with "
                "resetSimulation(pybullet.RESET_USE_DEFORMABLE_WORLD) before anything is loaded (sim.world.World "
                "does so for tasks with needs_deformable_world = True)")
        c, cfg, table = self.client, self.config, self.world.table
        s = self._scale = float(cfg.size_scale)
        jx, jy = self.rng.uniform(-cfg.position_jitter, cfg.position_jitter, size=2)
        yaw = float(self.rng.uniform(-cfg.yaw_jitter, cfg.yaw_jitter))
        ox, oy = cfg.object_offset
        pos = [table.center[0] + NOMINAL_OFFSET[0] + ox + jx, table.center[1] + NOMINAL_OFFSET[1] + oy + jy,
               table.center[2]]
        self.basket_id = c.loadURDF(str(BASKET_URDF), basePosition=pos,
                                    baseOrientation=c.getQuaternionFromEuler([0, 0, yaw]), globalScaling=s)
        roll, pitch = self.rng.uniform(-CLOTH_TILT, CLOTH_TILT, size=2)
        cloth_yaw = float(self.rng.uniform(-math.pi, math.pi))
        offset = self.rng.uniform(-0.01, 0.01, size=2) * s  # the cloth's half-diagonal fits inside
        self.cloth_id = c.loadSoftBody(
            str(_cloth_obj(CLOTH_GRID, CLOTH_SIZE * s)),
            basePosition=[pos[0] + offset[0], pos[1] + offset[1], pos[2] + CLOTH_DROP_HEIGHT * s],
            baseOrientation=c.getQuaternionFromEuler([roll, pitch, cloth_yaw]), mass=CLOTH_MASS, **CLOTH_PARAMS,
        )
        c.changeVisualShape(self.cloth_id, -1, rgbaColor=[0.25, 0.42, 0.80, 1])
        robot = self.world.robot
        robot.reset(self.start_pose())  # out of the way while the cloth settles
        for _ in range(CLOTH_SETTLE_STEPS):
            c.stepSimulation()
        self.grip = ClothGrip(robot, self.cloth_id, cloth_triangles(CLOTH_GRID), s).install()

    def keypoints(self) -> np.ndarray:
        """(1, 3): the cloth's centroid (mean of its simulation nodes), world frame."""
        return self.nodes().mean(axis=0)[None, :]

    def anchor_keypoints(self) -> np.ndarray:
        """(1, 3): the centre of the basket's outer wall that faces the robot's approach (its outward normal the
        nearest to world −x, whatever the basket's yaw), half the rim's height up, world frame. The garment lies
        flat on the basket's floor: from far the front wall hides it, and this wall is what a far view shows."""
        p, r = self.basket_frame()
        normals = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0]])
        n = normals[int(np.argmin((normals @ r.T)[:, 0]))]
        s = self._scale
        return (p + r @ (n * BASKET_OUTER_HALF * s + np.array([0.0, 0.0, 0.5 * BASKET_RIM * s])))[None, :]

    # ------------------------------------------------------------------ privileged state
    def nodes(self) -> np.ndarray:
        """(N, 3) cloth node positions [m], world frame."""
        return cloth_nodes(self.client, self.cloth_id)

    def basket_frame(self) -> tuple[np.ndarray, np.ndarray]:
        """World pose of the basket's origin (footprint centre, bottom): position (3,), rotation (3, 3)."""
        c = self.client
        com, quat = c.getBasePositionAndOrientation(self.basket_id)
        rot = np.array(c.getMatrixFromQuaternion(quat)).reshape(3, 3)
        local_com = np.array(c.getDynamicsInfo(self.basket_id, -1)[3])  # inertial origin in the URDF frame
        return np.asarray(com) - rot @ local_com, rot

    def nodes_in_basket(self) -> np.ndarray:
        """(N, 3) node positions in the basket frame (x, y footprint, z up from its bottom)."""
        p, r = self.basket_frame()
        return (self.nodes() - p) @ r

    def inside_fraction(self) -> float:
        """Fraction of the cloth's nodes inside the basket's interior volume."""
        local = self.nodes_in_basket()
        inner, rim = BASKET_INNER_HALF * self._scale, BASKET_RIM * self._scale
        inside = (np.abs(local[:, 0]) <= inner) & (np.abs(local[:, 1]) <= inner) & (local[:, 2] <= rim)
        return float(inside.mean())

    def centroid_outside_footprint(self) -> bool:
        c = self.nodes_in_basket().mean(axis=0)
        return bool(max(abs(c[0]), abs(c[1])) > BASKET_OUTER_HALF * self._scale)

    # ------------------------------------------------------------------ Task
    def update(self) -> np.ndarray:
        if self.grip.holding:
            self.flags[0] = True
        self.flags[1] = self.centroid_outside_footprint() and self.inside_fraction() <= TAKE_MAX_INSIDE
        return self.flags

    def make_expert(self) -> "RetrieveClothingExpert":
        return RetrieveClothingExpert(self)


# ---------------------------------------------------------------------- the expert
WORK_OFFSET = (0.58, -0.12)  # m, the grasp point's (x, y) in the base frame at the working pose
PICK_RADIUS = 0.06  # m, the expert pinches the highest node within this (x, y) distance of the centroid
PREGRASP_HEIGHT = 0.12  # m above the grasp point
FINGERTIP_CLEARANCE = 0.014  # m, lowest TCP target above the basket's floor (fingertips 24 mm below the TCP): the
# fingertips are commanded 10 mm into the floor, so they press on it, as a teleoperator pinching a flat cloth
# would. The pinch tolerates ~6 mm between the fingertips and the cloth; with the former 0.026 (fingertips 2 mm
# above the floor) a policy that copies the reached height 3-5 mm too high misses (docs/model.md, tenth session).
# The reached height is the contact's either way; the command is what differs. Pressed 14 mm (0.010) the
# fingers can jam on the floor and not close (random_start episode 14: 19/20).
LIFT_HEIGHT = 0.30  # m, TCP height above the rim while carrying (the hanging cloth clears the rim)
CARRY_OFFSET = (-0.03, -0.36)  # m, carry displacement (world x, y; the expert keeps yaw 0): to the robot's right


class RetrieveClothingExpert(PhaseExpert):
    """Scripted expert of retrieve_clothing (see the module docstring); deterministic given the world."""

    def __init__(self, task: RetrieveClothing) -> None:
        self.task = task
        super().__init__(ExpertContext(task.world.robot))

    def grasp_point(self) -> np.ndarray:
        """(3,) the cloth node to pinch now: the highest one within PICK_RADIUS of the centroid (x, y)."""
        nodes = self.task.nodes()
        d = np.linalg.norm(nodes[:, :2] - nodes[:, :2].mean(axis=0), axis=1)
        near = np.flatnonzero(d <= PICK_RADIUS * self.task._scale)
        if near.size == 0:
            near = np.array([int(np.argmin(d))])
        return nodes[near[np.argmax(nodes[near, 2])]]

    def _grasp_tcp(self) -> np.ndarray:
        """(4, 4) TCP pose that puts the pinch point on the grasp node, the fingertips above the floor."""
        task, s = self.task, self.task._scale
        g = self.grasp_point()
        floor = task.basket_frame()[0][2] + 0.01 * s
        z = max(g[2] + GRIP_PINCH_DEPTH, floor + FINGERTIP_CLEARANCE)
        return pose([g[0], g[1], z], grasp_rotation(0.0))

    def phases(self) -> list:
        task = self.task
        s = task._scale

        def drive(ctx, q):
            g = self.grasp_point()
            base = (g[0] - WORK_OFFSET[0], g[1] - WORK_OFFSET[1], 0.0)
            q_at = with_base(q, base)
            sol, _ = ctx.ik_best([translated(self._grasp_tcp(), dz=PREGRASP_HEIGHT * s)], q_at)
            return with_fingers(sol, 0.04)

        def lift(ctx, q):
            t = ctx.tcp_pose(q)
            t[2, 3] = task.basket_frame()[0][2] + (BASKET_RIM + LIFT_HEIGHT) * s
            return t

        def carry(ctx, q):
            return translated(ctx.tcp_pose(q), *CARRY_OFFSET)

        return [
            JointMove("drive", drive, speed=0.85),
            CartesianMove("descend", lambda ctx, q: self._grasp_tcp(), speed=0.15),
            GripperMove("close", 0.0, speed=0.9),
            Hold("pinch", 2),
            CartesianMove("lift", lift, speed=0.25),
            CartesianMove("carry", carry, speed=0.2),
            Hold("hold", 1),
        ]
