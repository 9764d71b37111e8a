"""Run one task episode in the twin: the shared closed loop for collection, evaluation and tests.

    with World(WorldConfig(task="take_kettle", seed=3)) as world:
        result = run_task_episode(world, world.task.make_expert(), horizon=150)
    result.final_flags   # (K,) bool — the paper's stage success after the last step
    result.flags         # (T, K) bool per step; result.log is robot_hal.loop.EpisodeLog

The loop is robot_hal.loop.run_episode (observe -> policy -> safety -> ruckig servo -> twin at
10 Hz); this module only adds the task's stage checks after every control step and an optional
per-step callback (`on_step(t, obs, action, result, flags)`) for recording datasets or videos.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from robot_hal.loop import EpisodeLog, Policy, run_episode
from sim.world import World


@dataclass
class TaskEpisode:
    task: str
    stage_names: tuple[str, ...]
    flags: np.ndarray  # (T, K) bool
    log: EpisodeLog

    @property
    def final_flags(self) -> np.ndarray:
        return self.flags[-1] if len(self.flags) else np.zeros(len(self.stage_names), dtype=bool)

    @property
    def success(self) -> bool:
        return bool(self.final_flags[-1])

    def stages(self) -> dict[str, bool]:
        return {n: bool(f) for n, f in zip(self.stage_names, self.final_flags)}


def run_task_episode(world: World, policy: Policy, horizon: int, on_step: Callable | None = None) -> TaskEpisode:
    """Reset the world, run `horizon` control steps of `policy`, evaluate stages after each step."""
    task = world.task
    flags: list[np.ndarray] = []

    def _on_step(t, obs, action, res):
        f = task.update().copy()
        flags.append(f)
        if on_step is not None:
            on_step(t, obs, action, res, f)

    world.task.flags[:] = False
    log = run_episode(world.robot, policy, horizon, home=task.start_pose(), on_step=_on_step)
    return TaskEpisode(task=task.name, stage_names=tuple(task.stage_names), flags=np.array(flags, dtype=bool).reshape(-1, len(task.stage_names)), log=log)
