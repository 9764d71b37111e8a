"""place_coffee: stage checks on hand-set states (its expert run is in the task contract, test_task_contract.py)."""
import math

import numpy as np
import pybullet
import pytest

from sim.tasks.place_coffee import COASTER_THICKNESS, CUP_HEIGHT, PlaceCoffee
from sim.world import World, WorldConfig


@pytest.fixture
def world():
    w = World(WorldConfig(task="place_coffee", seed=0, render=False))
    yield w
    w.close()


def _put_cup(world, dx=0.0, dy=0.0, on_coaster=True, quat=(0, 0, 0, 1), z_extra=0.0, settle=60):
    task: PlaceCoffee = world.task
    c = world.client
    cx, cy, cz = c.getBasePositionAndOrientation(task.coaster_id)[0]
    base = cz + COASTER_THICKNESS / 2 if on_coaster else world.table.center[2]
    c.resetBasePositionAndOrientation(task.cup_id, [cx + dx, cy + dy, base + CUP_HEIGHT / 2 + z_extra], quat)
    c.resetBaseVelocity(task.cup_id, [0, 0, 0], [0, 0, 0])
    for _ in range(settle):
        c.stepSimulation()
    return task.update().copy()


def test_objects_start_apart_and_not_placed(world):
    flags = world.task.update()
    assert flags.tolist() == [False, False]
    assert world.task.measure()["distance"] > 0.1


def test_cup_centred_on_coaster_is_precise(world):
    assert _put_cup(world).tolist() == [True, True]


def test_cup_off_centre_on_coaster_is_only_coarse(world):
    flags = _put_cup(world, dx=0.035)
    assert flags.tolist() == [True, False]
    assert 0.02 < world.task.measure()["distance"] < 0.06


def test_cup_on_table_beside_coaster_fails(world):
    assert _put_cup(world, dy=-0.15, on_coaster=False).tolist() == [False, False]


def test_cup_lying_on_its_side_is_not_precise(world):
    flags = _put_cup(world, quat=pybullet.getQuaternionFromEuler([math.pi / 2, 0, 0]), z_extra=-0.01, settle=240)
    m = world.task.measure()
    assert m["tilt_deg"] > 60
    assert not flags[1]


def test_moving_or_held_cup_is_not_placed(world):
    task = world.task
    assert _put_cup(world).tolist() == [True, True]
    world.client.resetBaseVelocity(task.cup_id, [0.3, 0, 0], [0, 0, 0])
    assert task.update().tolist() == [False, False]
    _put_cup(world)
    task.cup_held = lambda: True  # as if a finger still touched it
    assert task.update().tolist() == [False, False]


def test_seeded_layout_differs_between_seeds():
    poses = []
    for seed in (1, 2):
        with World(WorldConfig(task="place_coffee", seed=seed, render=False)) as w:
            poses.append((w.task.initial["cup_xy"], w.task.initial["coaster_xy"], w.task.initial["cup_yaw"]))
    assert not np.allclose(poses[0][0], poses[1][0])
    assert not np.allclose(poses[0][1], poses[1][1])


def test_an_expert_reset_with_the_cup_in_hand_lifts_carries_and_places_it():
    """A DAgger takeover after the learner's grasp: the expert, reset with the cup held, does not start
    over from the drive (which opens the fingers and drops the cup) but lifts, carries and places it."""
    from sim.episode import run_task_episode
    from studies.dagger import TakeoverPolicy

    def held_steps():
        with World(WorldConfig(task="place_coffee", seed=2, render=False)) as w:
            held = []
            run_task_episode(w, w.task.make_expert(), 150,
                             on_step=lambda t, *a: held.append(w.task.assist.is_holding(w.task.cup_id)))
            return held
    held = held_steps()
    k = held.index(True) + 3  # three steps into the lift
    with World(WorldConfig(task="place_coffee", seed=2, render=False)) as w:
        taker = TakeoverPolicy(w.task.make_expert(), w.task.make_expert(), k)
        phases = []
        ep = run_task_episode(w, taker, 150, on_step=lambda t, *a: phases.append(taker.expert.phase))
        assert phases[k] == "lift" and "drive" not in phases[k:] and "close" not in phases[k:]
        assert ep.flags[-1].all()  # coarse and precise: placed upright on the coaster's centre
