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

A cruise (`cruise_speed` > 0, `draw_cruise_tempo`, `collect --tempo cruise`) changes the drive's
shape, not only its timing. The min-jerk drive moves base and arm together in a time the arm's
joints set, so from any start the base stops after ~5 s: a longer drive is a faster one (issue 21,
docs/model.md). A teleoperator instead drives at one speed until the scene looks right: the base
accelerates over CRUISE_RAMP_STEPS, cruises at `cruise_speed` m/s, and brakes over as many steps, so
the drive's duration grows with its length. The arm, lift and fingers make the drive's min-jerk
move to their goal at the drive's own speed, timed by `reach` (sim.phases.CruiseMove): "arrive"
(the default) ends it as the base arrives, so while the base cruises from far the arm still holds
its start pose and nothing but the images says how far there is to go; "set_off" starts it as the
robot sets off (so from far the arm waits at its goal while the base cruises on). `stop_offset`
moves where a cruise stops along its way (m, + further): a teleoperator never stops on the mark, and
with it the demonstrations' reach (the approach phases plan from where the base stopped) shows how
to make up for a stop a few cm off, which a policy that stops on what it sees needs.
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
#: The cruise speeds [m/s] `draw_cruise_tempo` draws from (uniform), and the steps of the speed ramps at
#: either end of a cruise (a sin² profile: zero speed and acceleration at rest). At 0.08 m/s a 0.85 m
#: start cruises ~120 steps, so cruise collections need a longer horizon (`collect --horizon 250`).
CRUISE_SPEED = (0.08, 0.16)
CRUISE_RAMP_STEPS = 8
#: The cruise speeds `Tempo` accepts [m/s] (the base's max_velocity is 0.6 m/s).
CRUISE_LIMITS = (0.02, 0.4)
#: When a cruise's arm moves: its move ends as the base arrives, or starts as the robot sets off.
REACHES = ("arrive", "set_off")
#: The largest |stop_offset| a Tempo accepts [m].
MAX_STOP_OFFSET = 0.1


def check_cruise_speed(speed) -> tuple[float, float]:
    """(lo, hi) m/s of a cruise-speed draw, CRUISE_LIMITS[0] ≤ lo ≤ hi ≤ CRUISE_LIMITS[1]; else ValueError."""
    ok = (isinstance(speed, (tuple, list)) and len(speed) == 2
          and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in speed))
    if not ok or not CRUISE_LIMITS[0] <= speed[0] <= speed[1] <= CRUISE_LIMITS[1]:
        raise ValueError(f"cruise speed range {speed!r}: allowed two speeds lo ≤ hi in "
                         f"{CRUISE_LIMITS[0]} .. {CRUISE_LIMITS[1]} m/s")
    return float(speed[0]), float(speed[1])


@dataclass(frozen=True)
class Tempo:
    speed_scale: float = 1.0
    pause_before: int = 0
    pause_during: int = 0
    pause_at: float = 0.5
    cruise_speed: float = 0.0  # m/s; 0 = the min-jerk drive, > 0 = a cruise at this base speed
    reach: str = "arrive"      # a cruise's arm move: ends as the base arrives | starts as it sets off
    stop_offset: float = 0.0   # m: a cruise stops this much further along its way than the drive's goal

    def __post_init__(self) -> None:
        if not 0.05 <= self.speed_scale <= 1.0:
            raise ValueError(f"Tempo.speed_scale={self.speed_scale}: allowed 0.05..1.0 (times the drive's own speed)")
        for key in ("pause_before", "pause_during"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise ValueError(f"Tempo.{key}={v!r}: allowed an integer ≥ 0 (control steps)")
        if not 0.0 < self.pause_at < 1.0:
            raise ValueError(f"Tempo.pause_at={self.pause_at}: allowed 0 < pause_at < 1 (a fraction of the drive)")
        c = self.cruise_speed
        if isinstance(c, bool) or not isinstance(c, (int, float)) or not (c == 0 or CRUISE_LIMITS[0] <= c <= CRUISE_LIMITS[1]):
            raise ValueError(f"Tempo.cruise_speed={c!r}: allowed 0 (the min-jerk drive) or "
                             f"{CRUISE_LIMITS[0]}..{CRUISE_LIMITS[1]} m/s (a cruise)")
        if self.reach not in REACHES:
            raise ValueError(f"Tempo.reach={self.reach!r}: allowed {list(REACHES)}")
        o = self.stop_offset
        if isinstance(o, bool) or not isinstance(o, (int, float)) or not abs(o) <= MAX_STOP_OFFSET or (o != 0 and not self.cruise):
            raise ValueError(f"Tempo.stop_offset={o!r}: allowed -{MAX_STOP_OFFSET}..{MAX_STOP_OFFSET} m, and 0 unless a cruise")

    @property
    def fixed(self) -> bool:
        return self == Tempo()

    @property
    def cruise(self) -> bool:
        return self.cruise_speed > 0

    def to_dict(self) -> dict:
        """The fields as plain numbers (`reach` a name); `cruise_speed` and `reach` only for a cruise
        (older metadata stays equal)."""
        d = {k: (v if isinstance(v, str) else float(v) if isinstance(v, float) else int(v)) for k, v in asdict(self).items()}
        if not self.cruise:
            d.pop("cruise_speed"), d.pop("reach")
        if self.stop_offset == 0:
            d.pop("stop_offset")
        return d


def _draw_pauses(rng: np.random.Generator) -> dict:
    """The pauses of a drawn tempo (draw order: before, whether to pause, during, at)."""
    before = int(rng.integers(PAUSE_BEFORE[0], PAUSE_BEFORE[1] + 1))
    pauses = bool(rng.random() < 0.5)
    during = int(rng.integers(max(1, PAUSE_DURING[0]), PAUSE_DURING[1] + 1))
    at = float(rng.uniform(*PAUSE_AT))
    return {"pause_before": before, "pause_during": during if pauses else 0, "pause_at": round(at, 4)}


def draw_tempo(rng: np.random.Generator) -> Tempo:
    """One demonstration's tempo from the ranges above (draw order: speed, then the pauses)."""
    speed = float(rng.uniform(*SPEED_SCALE))
    return Tempo(speed_scale=round(speed, 4), **_draw_pauses(rng))


def draw_cruise_tempo(rng: np.random.Generator, reach: str = "arrive", stop_jitter: float = 0.0,
                      speed: tuple[float, float] = CRUISE_SPEED) -> Tempo:
    """One demonstration's cruise: a speed drawn uniformly in `speed` (m/s, default CRUISE_SPEED), then the
    pauses as `draw_tempo` draws them, then (only with `stop_jitter` > 0) a stop offset
    U[-stop_jitter, +stop_jitter] m; the arm's speed is not scaled, its move timed by `reach` (REACHES)."""
    check_cruise_speed(speed)
    speed = float(rng.uniform(*speed))
    pauses = _draw_pauses(rng)
    offset = round(float(rng.uniform(-stop_jitter, stop_jitter)), 4) if stop_jitter > 0 else 0.0
    return Tempo(cruise_speed=round(speed, 4), reach=reach, stop_offset=offset, **pauses)
