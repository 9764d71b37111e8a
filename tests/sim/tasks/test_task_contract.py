"""The task contract, run over every task in the registry (sim.tasks.TASK_REGISTRY): a task is
registered under its name with two stages; nothing is achieved at the start; its scripted expert
succeeds on every stage without a clipped target and without its body touching the furniture, twice
identically from the same seed, while a base that drives on past the working pose is counted touching; and a
latched stage (`Task.latched_stages`), once reached, stays reached. A new task passes this by adding
one row to EXPERT_RUNS; its own geometry and stage checks stay in its own test file."""
from __future__ import annotations

import numpy as np
import pytest

from sim.episode import run_task_episode
from sim.tasks import TASK_REGISTRY, TaskConfig
from sim.tasks.open_microwave import OPEN_ANGLE
from sim.world import World, WorldConfig

# task → (world seed, task config, what else its expert run must show beside the contract)
EXPERT_RUNS = {
    "place_coffee": (7, TaskConfig(lateral_offset=0.15), lambda w, expert: expert.phase == "done"),
    "open_microwave": (11, TaskConfig(lateral_offset=0.15),
                       lambda w, expert: expert.phase == "done" and expert.ctx.ik_failures == 0
                       and w.task.door_angle() > OPEN_ANGLE),
    "take_kettle": (11, TaskConfig(lateral_offset=-0.15, yaw_jitter=0.52),
                    lambda w, expert: w.task.assist.attached is not None),  # still in the hand at the end
    "retrieve_clothing": (7, TaskConfig(lateral_offset=-0.15),
                          lambda w, expert: expert.phase == "done" and expert.ctx.ik_failures == 0),
}


def test_every_registered_task_has_an_expert_run():
    assert sorted(EXPERT_RUNS) == sorted(TASK_REGISTRY)


@pytest.mark.parametrize("name", sorted(TASK_REGISTRY))
def test_registered_with_two_stages_and_nothing_achieved_at_the_start(name):
    cls = TASK_REGISTRY[name]
    assert cls.name == name and len(cls.stage_names) == 2
    assert set(cls.latched_stages) <= set(cls.stage_names)
    with World(WorldConfig(task=name, seed=0, render=False)) as w:
        assert isinstance(w.task, cls)
        assert not w.task.update().any()


@pytest.mark.parametrize("name", sorted(TASK_REGISTRY))
def test_the_expert_succeeds_deterministically_and_latched_stages_stay(name):
    seed, config, extra = EXPERT_RUNS[name]
    runs = []
    for _ in range(2):
        with World(WorldConfig(task=name, seed=seed, task_config=config, render=False)) as w:
            expert = w.task.make_expert()
            ep = run_task_episode(w, expert, 150)
            runs.append((ep.log.final_motor.copy(), ep.flags.copy()))
            assert ep.log.n_clipped == 0, "the expert's targets fit the safety limits"
            assert ep.body_contact_steps == 0, "the expert's chassis, torso and head never touch the furniture"
            assert extra(w, expert)
    (m0, f0), (m1, f1) = runs
    np.testing.assert_array_equal(m0, m1)
    np.testing.assert_array_equal(f0, f1)
    assert f0[-1].all(), f"final stages {dict(zip(TASK_REGISTRY[name].stage_names, f0[-1]))}"
    for k, stage in enumerate(TASK_REGISTRY[name].stage_names):
        if stage in TASK_REGISTRY[name].latched_stages:
            first = int(np.argmax(f0[:, k]))
            assert f0[first:, k].all(), f"latched stage {stage!r} dropped after step {first}"


@pytest.mark.parametrize("name", sorted(TASK_REGISTRY))
def test_a_later_stage_counts_only_after_the_earlier_ones(name, monkeypatch):
    """The paper's staged criteria (Table II: coarse ≥ precise, insert ≥ pull, grasp ≥ lift / take): a
    final stage reached without the first — a cloth knocked out of the basket by a flailing arm, a door
    swung open without the handle engaged — is no success, in the per-step flags and the episode's result."""
    from robot_hal.loop import PolicyAction
    from sim.episode import TaskSteps

    class Still:
        def reset(self):
            pass

        def step(self, obs):
            return PolicyAction(None)

    with World(WorldConfig(task=name, seed=0, render=False)) as w:
        steps = TaskSteps(w)
        steps.reset()

        def only_the_last():
            w.task.flags[:] = [False, True]
            return w.task.flags
        monkeypatch.setattr(w.task, "update", only_the_last)
        np.testing.assert_array_equal(steps.after_command(), [False, False])
        ep = run_task_episode(w, Still(), 2)
        assert not ep.success and not ep.flags.any() and not any(ep.stages().values())

        def both():
            w.task.flags[:] = [True, True]
            return w.task.flags
        monkeypatch.setattr(w.task, "update", both)
        assert run_task_episode(w, Still(), 2).success


@pytest.mark.parametrize("name", sorted(TASK_REGISTRY))
def test_a_base_that_drives_on_into_the_furniture_is_counted(name):
    """World.body_contact: a base told to keep driving forward (0.05 m a step from the 50 cm start) meets
    the table or the task's furniture, and the episode counts the steps it ends touching them."""
    from robot_hal.loop import PolicyAction

    class DriveOn:
        def reset(self):
            self.target = None

        def step(self, obs):
            if self.target is None:
                self.target = np.array(obs.motor, dtype=np.float64)
            self.target = self.target.copy()
            self.target[9] += 0.05
            return PolicyAction(self.target)

    with World(WorldConfig(task=name, seed=0, render=False)) as w:
        ep = run_task_episode(w, DriveOn(), 40)
        assert ep.body_contact_steps > 0
        assert ep.log.base_distance < 40 * 0.05 - 0.1  # the furniture stopped it short of the commanded 2 m
