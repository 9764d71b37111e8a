"""Run one task episode in the twin: the shared closed loop for collection, evaluation and tests.

    with World(WorldConfig(task="take_kettle", seed=3)) as world:
        result = run_task_episode(world, world.task.make_expert(), horizon=150)
    result.final_flags   # (K,) bool — the paper's stage success after the last step
    result.flags         # (T, K) bool per step; result.log is robot_hal.loop.EpisodeLog

The loop is robot_hal.loop.run_episode (observe -> policy -> safety -> ruckig servo -> twin at
10 Hz); this module only adds the task's stage checks after every control step and an optional
per-step callback (`on_step(t, obs, action, result, flags)`) for recording datasets or videos.

What the task adds to the loop lives in one place, `TaskSteps`, used by `run_task_episode` (the
loop calls the policy) and by `studies.envs` (a Gymnasium caller owns the loop and hands in targets):

    steps = TaskSteps(world)
    obs = steps.reset()                        # flags cleared, robot at the task's start pose
    obs, res, flags = steps.step(target)       # robot.command(target) -> task.update() -> observe()

`scenario_world(spec, render)` builds the World of one scenario episode (`studies.scenario.EpisodeSpec`),
the same for the episode runner of sweeps and collection (`studies.rollout`) and the Gymnasium environments.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from robot_hal.interface import CommandResult, Observation
from robot_hal.loop import EpisodeLog, Policy, run_episode
from sim.world import World, WorldConfig


@dataclass
class TaskEpisode:
    task: str
    stage_names: tuple[str, ...]
    flags: np.ndarray  # (T, K) bool
    log: EpisodeLog
    body_contact_steps: int = 0  # control steps that ended with the robot's body touching the furniture (World.body_contact)

    @property
    def final_flags(self) -> np.ndarray:
        return self.flags[-1] if len(self.flags) else np.zeros(len(self.stage_names), dtype=bool)

    @property
    def success(self) -> bool:
        return bool(self.final_flags[-1])

    def stages(self) -> dict[str, bool]:
        return {n: bool(f) for n, f in zip(self.stage_names, self.final_flags)}


class TaskSteps:
    """The task's part of an episode, one control step at a time (see the module docstring).

    `home()` clears the stage flags and returns the start pose the robot is reset to;
    `after_command()` evaluates the stages once the robot has moved for one control period."""

    def __init__(self, world: World) -> None:
        self.world = world

    def home(self) -> np.ndarray:
        self.world.task.flags[:] = False
        return self.world.task.start_pose()

    def after_command(self) -> np.ndarray:
        """(K,) bool stages reached after this control step (an owned copy; nested, `Task.stages_reached`)."""
        self.world.task.update()
        return self.world.task.stages_reached()

    def reset(self) -> Observation:
        return self.world.robot.reset(self.home())

    def step(self, target: np.ndarray | None) -> tuple[Observation, CommandResult, np.ndarray]:
        """The loop's order for one period: command (safety -> servo -> twin), stages, observe."""
        res = self.world.robot.command(target)
        flags = self.after_command()
        return self.world.robot.observe(), res, flags


def scenario_world(spec, render: bool = True, visuals: bool = True) -> World:
    """The World of one scenario episode: its task seed, start, target settings and visual conditions
    (`visuals=False`: the plain twin scene, in which demonstrations are collected)."""
    from sim.tasks import TaskConfig

    return World(WorldConfig(task=spec.task, seed=spec.seed, task_config=TaskConfig(**spec.task_config_kwargs()),
                             visual=spec if visuals else None, render=render))


def run_task_episode(world: World, policy: Policy, horizon: int, on_step: Callable | None = None) -> TaskEpisode:
    """Reset the world, run `horizon` control steps of `policy`, evaluate stages after each step."""
    task = world.task
    steps = TaskSteps(world)
    flags: list[np.ndarray] = []
    contacts = 0

    def _on_step(t, obs, action, res):
        nonlocal contacts
        f = steps.after_command()
        flags.append(f)
        contacts += world.body_contact()
        if on_step is not None:
            on_step(t, obs, action, res, f)

    log = run_episode(world.robot, policy, horizon, home=steps.home(), on_step=_on_step)
    return TaskEpisode(task=task.name, stage_names=tuple(task.stage_names), flags=np.array(flags, dtype=bool).reshape(-1, len(task.stage_names)), log=log,
                       body_contact_steps=contacts)
