"""The task boundary: one module per task in `sim/tasks/`, each a `Task` subclass.

A task owns its objects (primitive geometry, models in `urdf/objects/`), their seeded randomization,
its stage checks (computed from privileged sim state) and its scripted expert. The `World`
(`sim.world`) owns the client, the table, the robot and the visual conditions, and drives the task:

    task = make_task(name, world, config, rng)   # world.client / world.robot / world.table exist
    task.build()                                 # spawn objects (poses drawn from rng)
    obs = robot.reset(task.start_pose())         # the robot starts back from its working pose
    each control step:  flags = task.update()    # (K,) bool stage flags after this step
    expert = task.make_expert()                  # a robot_hal.loop.Policy using privileged state

Geometry conventions (world frame, metres, radians): the robot's *working pose* is the base at the
origin facing +x. The table's top surface centre is `world.table.center` in front of it. The robot
starts `config.start_distance` behind the working pose (x = -start_distance) at lateral offset
`config.lateral_offset` (y), yaw 0, and drives forward before manipulating (paper, section IV).

Stage flags are the paper's two-stage success criteria (e.g. place_coffee: coarse, precise).
`update()` is called once per control step (10 Hz) after the robot moved; a task may latch a
stage that is an event (e.g. "insert" happened) and evaluate a state stage on the current state
(e.g. "pull": the door is open now). The stages are nested, as in the paper's Table II (coarse ≥ precise,
insert ≥ pull, grasp ≥ lift / take): `stages_reached()` counts a stage only when every stage before it counts
too, so a cloth knocked out of its basket without a grasp, or a door swung open without the handle having been
engaged, is no success. The episode's result is `stages_reached()` after its last step.
"""
from __future__ import annotations

import abc
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from robot_hal.interface import BASE_POSE

if TYPE_CHECKING:  # pragma: no cover
    from robot_hal.loop import Policy
    from sim.world import World

#: Taught lateral start offsets (m), as in the paper's three taught positions, and the unseen ones between them.
TAUGHT_LATERAL = (-0.15, 0.0, 0.15)
UNSEEN_LATERAL = (-0.075, 0.075)
#: Taught lateral placements of the task's objects (m, added to their nominal y), independent of the
#: start: "multiple taught positions are set at the target object" (paper, section IV). With the start
#: varying too, neither the start pose nor odometry tells where the object is; only the images do.
TAUGHT_PLACEMENT = (-0.05, 0.0, 0.05)
UNSEEN_PLACEMENT = (-0.025, 0.025)


@dataclass(frozen=True)
class TaskConfig:
    """Per-episode task settings (all concrete values; scenario ranges are sampled before this).

    start_distance:  m behind the working pose the robot starts (paper: 0.5; robustness study 1.0, 1.5)
    lateral_offset:  m, the robot's lateral start position (y)
    position_jitter: m, half-width of the uniform jitter of the target object's (x, y)
    yaw_jitter:      rad, half-width of the uniform jitter of the target object's yaw
    size_scale:      scale of the target object's size (1.0 nominal)
    object_offset:   (dx, dy) m added to the nominal placement of every task object (before the jitter)
    """

    start_distance: float = 0.5
    lateral_offset: float = 0.0
    position_jitter: float = 0.03
    yaw_jitter: float = 0.2
    size_scale: float = 1.0
    object_offset: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        off = tuple(float(v) for v in self.object_offset)
        if len(off) != 2 or not all(abs(v) <= 0.15 for v in off):
            raise ValueError(f"TaskConfig.object_offset={self.object_offset}: allowed (dx, dy), each within ±0.15 m")
        object.__setattr__(self, "object_offset", off)
        if not 0.0 <= self.start_distance <= 2.0:
            raise ValueError(f"TaskConfig.start_distance={self.start_distance}: allowed 0.0..2.0 m")
        if not 0.1 <= self.size_scale <= 3.0:
            raise ValueError(f"TaskConfig.size_scale={self.size_scale}: allowed 0.1..3.0")
        if self.position_jitter < 0 or self.yaw_jitter < 0:
            raise ValueError("TaskConfig.position_jitter and yaw_jitter must be >= 0")


class Task(abc.ABC):
    """One mobile-manipulation task in the twin. Subclasses set `name` and `stage_names`."""

    name: ClassVar[str]
    stage_names: ClassVar[tuple[str, ...]]
    #: True for tasks with soft bodies: the World then creates a deformable world before loading anything.
    needs_deformable_world: ClassVar[bool] = False
    #: The attribute holding the target object's body id (the object the scenario's `target` knobs
    #: jitter); distractors with `region.frame = "target"` are placed relative to it (`target_xy`).
    target_body_attr: ClassVar[str] = ""
    #: Stages that latch: once an event happened (a grasp, an insertion) the flag stays set for the rest
    #: of the episode; the others are evaluated on the current state at every step (the task contract
    #: test checks both, tests/sim/tasks/test_task_contract.py).
    latched_stages: ClassVar[tuple[str, ...]] = ()

    def __init__(self, world: "World", config: TaskConfig, rng: np.random.Generator) -> None:
        self.world = world
        self.client = world.client
        self.config = config
        self.rng = rng
        self.flags = np.zeros(len(self.stage_names), dtype=bool)

    @abc.abstractmethod
    def build(self) -> None:
        """Spawn the task's objects on the table, their poses drawn from `self.rng`."""

    @abc.abstractmethod
    def update(self) -> np.ndarray:
        """Evaluate the stage checks after a control step; store and return `self.flags` (K,) bool."""

    def stages_reached(self) -> np.ndarray:
        """(K,) bool, an owned copy: the flags of the last `update()` nested — stage k counts only when stages
        0..k-1 count too (the paper's staged criteria; see the module docstring)."""
        return np.logical_and.accumulate(self.flags)

    @abc.abstractmethod
    def make_expert(self) -> "Policy":
        """A scripted expert (robot_hal.loop.Policy) using privileged state and IK."""

    def keypoints(self) -> np.ndarray:
        """(K, 3) world positions [m] of the points an observer should look at (twin-only, privileged):
        the target object's part the expert acts on. Recorded with demonstrations (projected into the
        images) for the attention-tracking check and the optional object-point loss. Default: none."""
        return np.zeros((0, 3))

    def anchor_keypoints(self) -> np.ndarray:
        """(A, 3) world positions [m] of points on the fixture that holds the task's object, in view from every
        start (twin-only, privileged): where an attention point can find the task from far when the object
        itself is hidden — from 150 cm retrieve_clothing's garment lies behind the basket's front wall.
        `msarnn collect --anchor-keypoints` records them after `keypoints()`, so the keypoint term ties the next
        attention points to them. Default: none."""
        return np.zeros((0, 3))

    def start_pose(self) -> np.ndarray:
        """(13,) the robot's start pose: home arm, base at (-start_distance, lateral_offset, 0)."""
        from robot_hal.urdf_spec import HOME_POSE

        q = np.array(HOME_POSE, dtype=np.float64)
        q[BASE_POSE] = (-self.config.start_distance, self.config.lateral_offset, 0.0)
        return q

    def target_xy(self) -> tuple[float, float] | None:
        """The target object's (x, y) [m] in the table frame after build(), or None if the task names none."""
        if not self.target_body_attr:
            return None
        x, y, _ = self.client.getBasePositionAndOrientation(getattr(self, self.target_body_attr))[0]
        t = self.world.table
        dx, dy, c, s = x - t.center[0], y - t.center[1], np.cos(t.yaw), np.sin(t.yaw)
        return (float(c * dx + s * dy), float(-s * dx + c * dy))

    def settings(self) -> dict:
        """JSON-serialisable description of this episode's task settings (saved with datasets and results)."""
        d = {"task": self.name, **self.config.__dict__}
        d["object_offset"] = list(self.config.object_offset)
        return d


TASK_REGISTRY: dict[str, type[Task]] = {}


def register(cls: type[Task]) -> type[Task]:
    """Class decorator: add a Task subclass to the registry under `cls.name`."""
    if cls.name in TASK_REGISTRY:
        raise ValueError(f"task {cls.name!r} registered twice")
    TASK_REGISTRY[cls.name] = cls
    return cls


@dataclass(frozen=True)
class TableFrame:
    """The table top: centre of the top surface (x, y, z) [m], size (x, y) [m], yaw [rad]."""

    center: tuple[float, float, float] = (0.62, 0.0, 0.72)
    size: tuple[float, float] = (0.6, 1.2)
    yaw: float = 0.0
    extras: dict = field(default_factory=dict)
