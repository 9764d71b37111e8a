"""The seeded draws of one collection attempt (studies.collect, studies.dagger): where the robot starts and the
objects lie (`attempt_layout`, `attempt_spec`), the world seed (`episode_seed`), and the approach's start
distance and tempo (`attempt_variation`, the expert at that tempo `PacedExpert`). Each draw comes from a
generator seeded by the collection seed and the attempt index alone, with a stream of its own, so adding a
draw never moves another and the same seed gives the same dataset.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dataio.errors import InputError
from sim.tasks import TAUGHT_LATERAL, TAUGHT_PLACEMENT, TaskConfig
from sim.tempo import CRUISE_SPEED, Tempo, draw_cruise_tempo, draw_tempo
from studies.scenario import EpisodeSpec

HORIZON = 150
PLACEMENTS = ("taught", "fixed", "continuous", "wide")
#: half-width [m] of the object offsets of `placements="wide"`: twice the taught placements' range, so the
#: object moves in the image about as far as the starts move the scene (docs/model.md, "Placements as wide as the starts")
WIDE_PLACEMENT = 0.10
TEMPOS = ("fixed", "varied", "cruise", "cruise-set-off")
#: the largest --object-jitter [m]: each task object's (x, y) drawn in ± this around its place (the
#: scenario files' nominal is TaskConfig's 0.03); wider draws make the object's depth in the scene
#: something only the images tell (docs/model.md, "The object's depth")
MAX_OBJECT_JITTER = 0.10


def checked_object_jitter(value, where: str = "--object-jitter") -> float | None:
    """`value` as the half-width [m] of the objects' draw (None: the task's nominal), or an InputError
    naming `where` and the allowed range."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= MAX_OBJECT_JITTER:
        raise InputError(f"{where} {value!r}: allowed 0 .. {MAX_OBJECT_JITTER} m")
    return float(value)


def attempt_layout(attempt: int, placements: str = "taught", seed: int = 0) -> tuple[float, float]:
    """(lateral start offset, lateral object offset) [m] of attempt `attempt`: the 3 taught starts crossed
    with 3 taught placements ("taught"), the nominal place ("fixed"), or a uniform draw over the taught
    placement range seeded by (`seed`, `attempt`) ("continuous"), or both drawn ("wide"): the start
    uniformly over the taught starts' range [-15, +15] cm and the object offset, independently, over
    ±`WIDE_PLACEMENT` — the object's place in the image then is not told by the table's."""
    if placements not in PLACEMENTS:
        raise ValueError(f"placements {placements!r}: allowed {list(PLACEMENTS)}")
    n = len(TAUGHT_LATERAL)
    lateral = TAUGHT_LATERAL[attempt % n]
    if placements == "wide":
        rng = np.random.default_rng(np.random.SeedSequence([seed, attempt, 0x51DE]))
        lateral = float(rng.uniform(min(TAUGHT_LATERAL), max(TAUGHT_LATERAL)))
        return lateral, float(rng.uniform(-WIDE_PLACEMENT, WIDE_PLACEMENT))
    if placements == "taught":
        placement = TAUGHT_PLACEMENT[(attempt // n) % len(TAUGHT_PLACEMENT)]
    elif placements == "continuous":
        rng = np.random.default_rng(np.random.SeedSequence([seed, attempt, 0x91ACE]))
        placement = float(rng.uniform(min(TAUGHT_PLACEMENT), max(TAUGHT_PLACEMENT)))
    else:
        placement = 0.0
    return lateral, placement


def episode_seed(seed: int, attempt: int) -> int:
    """The world seed of attempt `attempt` in a collection seeded with `seed` (stable across versions)."""
    return int(np.random.SeedSequence([seed, attempt]).generate_state(1)[0])


def attempt_spec(task: str, index: int, seed: int, start_distance: float, lateral: float, placement: float,
                 horizon: int = HORIZON, object_jitter: float | None = None) -> EpisodeSpec:
    """The episode of attempt `index` as a scenario episode: the task's nominal jitter (or
    `object_jitter` [m], the half-width of each task object's (x, y) draw), world seed
    `episode_seed(seed, index)`, the given lateral start and object offset [m]."""
    nominal = TaskConfig()
    jitter = nominal.position_jitter if object_jitter is None else float(object_jitter)
    return EpisodeSpec(scenario="collect", label="nominal", task=task, episode=index, seed=episode_seed(seed, index),
                       horizon=horizon, start_distance=start_distance, lateral_offset=lateral, start_kind="range",
                       start_index=-1, position_jitter=jitter, yaw_jitter=nominal.yaw_jitter,
                       size_scale=nominal.size_scale, placement=placement)


@dataclass(frozen=True)
class PacedExpert:
    """The policy of a collection attempt at a drawn tempo, built in the worker (studies.rollout): the
    task's expert with `set_tempo(tempo)` (sim.tempo)."""

    tempo: Tempo

    def make(self, world, base: Path | None = None):
        expert = world.task.make_expert()
        expert.set_tempo(self.tempo)
        return expert

    def __str__(self) -> str:
        return f"expert at tempo {self.tempo.to_dict()}"


def attempt_variation(attempt: int, seed: int, start_distance: float, tempo: str, start_jitter: float,
                      stop_jitter: float = 0.0, cruise_speed: tuple[float, float] = CRUISE_SPEED) -> tuple[float, Tempo]:
    """(start distance [m], Tempo) of attempt `attempt`: `start_distance` plus a uniform draw in
    ±`start_jitter`, and the fixed tempo or one drawn by sim.tempo.draw_tempo ("varied") or
    draw_cruise_tempo ("cruise"; "cruise-set-off": the arm moving as it sets off), both from a generator seeded by (`seed`, `attempt`) of their own (the
    layout's draws are unchanged); a cruise's speed is drawn in `cruise_speed` (m/s)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, attempt, 0x7E3F0]))
    distance = round(start_distance + float(rng.uniform(-start_jitter, start_jitter)), 4) if start_jitter > 0 else start_distance
    draw = {"varied": draw_tempo, "cruise": lambda r: draw_cruise_tempo(r, stop_jitter=stop_jitter, speed=cruise_speed),
            "cruise-set-off": lambda r: draw_cruise_tempo(r, reach="set_off", stop_jitter=stop_jitter,
                                                          speed=cruise_speed)}.get(tempo)
    return distance, (draw(rng) if draw else Tempo())
