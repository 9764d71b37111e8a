"""Sampling a scenario's episodes: Scenario × episode index → a concrete EpisodeSpec.

    spec = draw_episode(load_scenario("scenarios/take_kettle/low_light.toml"), 3)   # = scenario.episode(3)

The seeding contract is the scenario module's (studies.scenario, "Seeding"): episode i of a scenario
with seed s takes its task seed from `default_rng([s, i])` and one independent stream per group of
knobs, `default_rng([s, i, k])` with k from _STREAM; every knob draws exactly once per episode.
Start slots and placements cycle through the taught and unseen offsets (sim.tasks).
"""
from __future__ import annotations

import math

import numpy as np

from sim.tasks import TAUGHT_LATERAL, TAUGHT_PLACEMENT, UNSEEN_LATERAL, UNSEEN_PLACEMENT
from studies.scenario import (BackgroundSpec, DistractorConfig, DistractorSpec, EpisodeSpec, LightingSpec, Range,
                              Scenario, Vec3)

_STREAM = {"start": 1, "target": 2, "lighting": 3, "background": 4, "camera": 5, "placement": 6, "distractors": 100}


def _sample3(v: Vec3, rng: np.random.Generator) -> tuple[float, float, float]:
    return (v[0].sample(rng), v[1].sample(rng), v[2].sample(rng))


def draw_episode(self: Scenario, i: int) -> EpisodeSpec:
    """The concrete spec of episode i (0 <= i < episodes) of scenario `self`, a pure function of (seed, i)."""
    if not isinstance(i, (int, np.integer)) or not 0 <= i < self.episodes:
        raise IndexError(f"{self.path}: episode {i!r} out of range 0..{self.episodes - 1}")
    i = int(i)
    task_seed = int(np.random.default_rng([self.seed, i]).integers(0, 2**31 - 1))

    def stream(name: str, extra: int = 0) -> np.random.Generator:
        return np.random.default_rng([self.seed, i, _STREAM[name] + extra])

    rs, st = stream("start"), self.start
    distance = st.distance.sample(rs)
    free = (st.lateral_range or Range(0.0, 0.0)).sample(rs)
    kind, index = _start_slot(st.lateral, st.unseen_every, i)
    base = free if kind == "range" else (TAUGHT_LATERAL if kind == "taught" else UNSEEN_LATERAL)[index]
    half = st.lateral_jitter.sample(rs)
    lateral = base + float(rs.uniform(-half, half))

    rt = stream("target")
    pj, yj, ss = (self.target.position_jitter.sample(rt), self.target.yaw_jitter.sample(rt),
                  self.target.size_scale.sample(rt))

    rl, lc = stream("lighting"), self.lighting
    intensity = lc.intensity.sample(rl)
    colour = _sample3(lc.colour, rl)
    direction = _sample3(lc.direction, rl)

    distractors: list[DistractorSpec] = []
    for g, dc in enumerate(self.distractors):
        distractors.extend(_sample_distractors(dc, stream("distractors", g)))

    rb, bc = stream("background"), self.background
    background = BackgroundSpec(
        kind=bc.kind, colour=_sample3(bc.colour, rb), texture=bc.texture,
        texture_colour=_sample3(bc.texture_colour, rb), texture_cells=bc.texture_cells,
        texture_seed=int(rb.integers(0, 2**31 - 1)), distance=bc.distance.sample(rb),
        width=bc.width.sample(rb), height=bc.height.sample(rb))
    noise = self.camera.noise_std.sample(stream("camera"))
    tg = self.target
    placement = tg.placement_range.sample(stream("placement"))
    pkind, pindex = _start_slot(tg.placement, tg.unseen_every, i // len(TAUGHT_LATERAL))
    if pkind != "range":
        placement = (TAUGHT_PLACEMENT if pkind == "taught" else UNSEEN_PLACEMENT)[pindex]
    return EpisodeSpec(
        scenario=self.name, label=self.label, task=self.task, episode=i, seed=task_seed,
        horizon=self.horizon, start_distance=distance, lateral_offset=lateral, start_kind=kind,
        start_index=index, position_jitter=pj, yaw_jitter=yj, size_scale=ss,
        lighting=LightingSpec(intensity=intensity, colour=colour, direction=direction, shadows=lc.shadows),
        distractors=tuple(distractors), background=background, camera_noise_std=noise,
        placement=float(placement), placement_kind=pkind)


def _start_slot(mode: str, every: int, i: int) -> tuple[str, int]:
    """(start_kind, index) of episode i; balanced cycling so small studies have exact counts."""
    if mode == "range":
        return "range", -1
    if mode == "taught":
        return "taught", i % len(TAUGHT_LATERAL)
    if mode == "unseen":
        return "unseen", i % len(UNSEEN_LATERAL)
    cycle, r = divmod(i, every)
    if r == every - 1:
        return "unseen", cycle % len(UNSEEN_LATERAL)
    return "taught", (cycle * (every - 1) + r) % len(TAUGHT_LATERAL)


def _sample_distractors(dc: DistractorConfig, rng: np.random.Generator) -> list[DistractorSpec]:
    present = rng.random() < dc.probability
    n = dc.count.sample_int(rng)
    out = []
    for _ in range(n if present else 0):
        shape = dc.shapes[int(rng.integers(len(dc.shapes)))]
        size = dc.size.sample(rng)
        colour = (tuple(float(c) for c in rng.uniform(0.05, 0.95, 3)) if dc.colour is None
                  else _sample3(dc.colour, rng))
        out.append(DistractorSpec(
            shape=shape, size=size, colour=colour, x=dc.region.x.sample(rng), y=dc.region.y.sample(rng),
            yaw=float(rng.uniform(-math.pi, math.pi)), frame=dc.region.frame,
            region_x=(dc.region.x.lo, dc.region.x.hi), region_y=(dc.region.y.lo, dc.region.y.hi),
            clearance=dc.clearance, motion=dc.motion, speed=dc.speed.sample(rng),
            amplitude=dc.amplitude.sample(rng), heading=float(rng.uniform(0, 2 * math.pi)),
            phase=float(rng.uniform(0, 2 * math.pi))))
    return out
