"""One episode's world: a BulletClient with the floor, the table, the robot, a task and its visuals.

    world = World(WorldConfig(task="place_coffee", seed=7))
    obs = world.reset()                 # robot at the task's start pose, first observation
    ... robot_hal.loop.run_episode(world.robot, policy, steps, on_step=...) ...
    flags = world.task.update()          # stage flags after each control step
    world.close()

Everything random in an episode comes from `WorldConfig.seed`: the task's object poses draw from
`np.random.default_rng([seed, 0])`, the visual conditions from `np.random.default_rng([seed, 1])`,
so the same config gives a bit-identical episode in any process. Each World owns one DIRECT
BulletClient (never the global client), so worlds run in parallel processes.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from robot_hal.bullet import bullet_client, connect, pybullet  # PyBullet without its start-up lines
from robot_hal.interface import CONTROL_RATE_HZ, Observation
from robot_hal.pybullet_robot import PyBulletRobot
from sim.tasks import TASK_REGISTRY, TableFrame, TaskConfig

URDF_DIR = Path(__file__).resolve().parents[1] / "urdf"
OBJECT_DIR = URDF_DIR / "objects"
SERVO_RATE_HZ = 240.0
#: the robot's links that must never touch the table or the task's objects (World.body_contact)
BODY_LINKS = ("base_link", "wheel_1", "wheel_2", "wheel_3", "torso_link", "head_link", "zed_camera")


@dataclass(frozen=True)
class WorldConfig:
    """task: a name in sim.tasks.TASK_REGISTRY; seed: drives every random draw of the episode;
    visual: an episode's concrete visual conditions (studies.scenario.EpisodeSpec) or None for nominal;
    render: False skips camera rendering (images are zeros) for fast physics-only runs."""

    task: str
    seed: int
    task_config: TaskConfig = field(default_factory=TaskConfig)
    visual: Any = None
    render: bool = True
    gui: bool = False

    def __post_init__(self) -> None:
        if self.task not in TASK_REGISTRY:
            raise ValueError(f"WorldConfig.task={self.task!r}: allowed {sorted(TASK_REGISTRY)}")


class World:
    def __init__(self, config: WorldConfig) -> None:
        self.config = config
        self.client = connect(gui=config.gui)
        c = self.client
        task_cls = TASK_REGISTRY[config.task]
        if getattr(task_cls, "needs_deformable_world", False):
            # soft bodies (the cloth) need the deformable world, chosen before anything is loaded
            c.resetSimulation(pybullet.RESET_USE_DEFORMABLE_WORLD)
        c.setGravity(0, 0, -9.81)
        c.setTimeStep(1.0 / SERVO_RATE_HZ)
        c.setPhysicsEngineParameter(numSolverIterations=60, deterministicOverlappingPairs=1)
        self.floor_id = self._make_floor()
        self._body_links: set[int] | None = None
        self.table = TableFrame()
        self.table_id = c.loadURDF(
            str(OBJECT_DIR / "table.urdf"),
            basePosition=[self.table.center[0], self.table.center[1], self.table.center[2] - 0.72],
            useFixedBase=True,
        )
        self.robot = PyBulletRobot(
            client=c, render=config.render, control_rate_hz=CONTROL_RATE_HZ, servo_rate_hz=SERVO_RATE_HZ
        )
        self.task = task_cls(self, config.task_config, np.random.default_rng([config.seed, 0]))
        n_before = c.getNumBodies()
        self.task.build()
        self.task_body_ids = [c.getBodyUniqueId(i) for i in range(n_before, c.getNumBodies())]
        self.visuals = None
        if config.visual is not None:
            from sim.visual import apply_visuals

            # the target's position only where a distractor is placed relative to it (region.frame = "target"),
            # so scenes without one stay exactly as they were
            near_target = any(d.frame == "target" for d in config.visual.distractors)
            self.visuals = apply_visuals(c, config.visual, table_frame=self.table, rng=np.random.default_rng([config.seed, 1]),
                                         target_xy=self.task.target_xy() if near_target else None,
                                         keep_out=self._task_footprints())
            settings = self.visuals.render_settings_kwargs
            if settings:
                from robot_hal.pybullet_robot import RenderSettings

                self.robot.set_render_settings(RenderSettings(**settings), rng=np.random.default_rng([config.seed, 2]))
            if getattr(self.visuals, "update", None) is not None:
                self.robot.step_hooks.append(lambda: self.visuals.update(self.robot.sim_time))

    def _make_floor(self) -> int:
        """The floor and a room around the scene: the cameras always see lit geometry (TinyRenderer
        leaves empty space unlit, so lighting conditions would not apply there)."""
        c = self.client
        col = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[5, 5, 0.01])
        vis = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=[5, 5, 0.01], rgbaColor=[0.55, 0.55, 0.52, 1])
        floor = c.createMultiBody(0, col, vis, basePosition=[0, 0, -0.01])
        wall = [0.86, 0.84, 0.78, 1]
        for pos, half in (([2.2, 0, 1.25], [0.02, 3.0, 1.25]), ([0, 3.0, 1.25], [3.0, 0.02, 1.25]),
                          ([0, -3.0, 1.25], [3.0, 0.02, 1.25]), ([-3.0, 0, 1.25], [0.02, 3.0, 1.25])):
            v = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=wall)
            c.createMultiBody(0, -1, v, basePosition=pos)
        return floor

    def _task_footprints(self) -> list[tuple[float, float, float]]:
        """(x, y, radius) circles in the table frame around the task's objects, kept clear of distractors."""
        out = []
        cx, cy = self.table.center[0], self.table.center[1]
        for body in self.task_body_ids:
            try:
                lo, hi = self.client.getAABB(body)
            except pybullet.error:  # soft bodies have no AABB query; the container around them does
                continue
            r = 0.5 * float(np.hypot(hi[0] - lo[0], hi[1] - lo[1]))
            out.append((0.5 * (lo[0] + hi[0]) - cx, 0.5 * (lo[1] + hi[1]) - cy, r))
        return out

    def body_contact(self) -> bool:
        """Whether a link of the robot's body (BODY_LINKS: chassis, wheels, torso, head — not the arms,
        which touch what they manipulate) touches the table or a task object, in the contacts of the
        last physics step. A policy that drives into the furniture would damage a real robot."""
        c, robot = self.client, self.robot
        if self._body_links is None:
            self._body_links = {robot.link_index(n) for n in BODY_LINKS}
        for other in (self.table_id, *self.task_body_ids):
            for pt in c.getContactPoints(bodyA=robot.body_id, bodyB=other):
                if pt[3] in self._body_links:  # linkIndexA
                    return True
        return False

    def reset(self) -> Observation:
        """Put the robot at the task's start pose; returns the first observation."""
        obs = self.robot.reset(self.task.start_pose())
        self.task.flags[:] = False
        return obs

    def close(self) -> None:
        self.robot.close()
        try:
            self.client.disconnect()
        except Exception:  # already disconnected
            pass

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
