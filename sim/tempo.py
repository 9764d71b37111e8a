"""The approach's tempo of a demonstration: how fast the expert drives and where it pauses.

    tempo = draw_tempo(np.random.default_rng(...))     # or Tempo() — the fixed tempo of every expert
    expert = task.make_expert(); expert.set_tempo(tempo)

A scripted expert drives the same way every time: in the odometry frame every take_kettle
demonstration moved the base exactly +0.500 m during steps ~3–50, so both the clock and the pose
said when to stop and the images never had to (issue 21; docs/datasets.md "Tempo"). A teleoperator
never drives twice alike. `Tempo` changes only the timing of the expert's `drive` phase — the path
(the same joint-space goal) and every later phase stay — by
  * `speed_scale`: the drive's speed (the fraction of each DoF's max velocity its min-jerk profile
    peaks at: 0.5 for place_coffee and take_kettle, 0.85 for the others) times this;
  * `pause_before`: control steps the robot holds still before it sets off;
  * `pause_during` steps of standing still after the fraction `pause_at` of the drive (two min-jerk
    segments that meet at rest, so no step exceeds the step limit).
`draw_tempo` draws one per demonstration from the collection's seeded generator; the collection
records it in every episode's metadata (`tempo`). Deterministic given the tempo.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

#: The ranges `draw_tempo` draws from (uniform; `pause_during` is 0 in half the draws). Together they
#: add at most ~35 control steps to take_kettle's 46-step drive: the lift still completes inside
#: the collection's 150-step horizon.
SPEED_SCALE = (0.72, 1.0)
PAUSE_BEFORE = (0, 6)
PAUSE_DURING = (0, 8)
PAUSE_AT = (0.3, 0.7)


@dataclass(frozen=True)
class Tempo:
    speed_scale: float = 1.0
    pause_before: int = 0
    pause_during: int = 0
    pause_at: float = 0.5

    def __post_init__(self) -> None:
        if not 0.05 <= self.speed_scale <= 1.0:
            raise ValueError(f"Tempo.speed_scale={self.speed_scale}: allowed 0.05..1.0 (times the drive's own speed)")
        for key in ("pause_before", "pause_during"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise ValueError(f"Tempo.{key}={v!r}: allowed an integer ≥ 0 (control steps)")
        if not 0.0 < self.pause_at < 1.0:
            raise ValueError(f"Tempo.pause_at={self.pause_at}: allowed 0 < pause_at < 1 (a fraction of the drive)")

    @property
    def fixed(self) -> bool:
        return self == Tempo()

    def to_dict(self) -> dict:
        return {k: (float(v) if isinstance(v, float) else int(v)) for k, v in asdict(self).items()}


def draw_tempo(rng: np.random.Generator) -> Tempo:
    """One demonstration's tempo from the ranges above (draw order: speed, before, whether to pause, during, at)."""
    speed = float(rng.uniform(*SPEED_SCALE))
    before = int(rng.integers(PAUSE_BEFORE[0], PAUSE_BEFORE[1] + 1))
    pauses = bool(rng.random() < 0.5)
    during = int(rng.integers(max(1, PAUSE_DURING[0]), PAUSE_DURING[1] + 1))
    at = float(rng.uniform(*PAUSE_AT))
    return Tempo(speed_scale=round(speed, 4), pause_before=before, pause_during=during if pauses else 0,
                 pause_at=round(at, 4))
