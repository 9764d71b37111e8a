"""Scenario and sweep files: evaluation conditions as data (TOML), validated when loaded — the schema.

Three files: this one (the typed schema: every table as a dataclass, the allowed keys, the concrete
EpisodeSpec), studies/scenario_file.py (reading, `extends`, validation) and studies/sampling.py
(episode i → EpisodeSpec); sweep files are studies/sweep_file.py.

    scn = load_scenario("scenarios/place_coffee/low_light.toml")   # -> Scenario (frozen)
    spec = scn.episode(3)              # -> EpisodeSpec: concrete floats, JSON-serialisable
    spec.to_dict(); EpisodeSpec.from_dict(d)
    sweep = load_sweep("scenarios/sweeps/table3.toml")             # -> Sweep (scenarios × policies)

A scenario names a task and how each of its episodes is set up: the robot's start (distance and
lateral offset), the jitter of the target object, lighting, visual distractors, a background board
and camera noise. The schema (every key, unit, default and range) is `docs/scenarios.md`. Units:
metres, radians, seconds; colours RGB in 0..1; camera noise in uint8 grey levels; horizon in
control steps at 10 Hz.

Validation: unknown keys, wrong types and out-of-range values raise `ScenarioError` (a ValueError)
whose message names the file, the dotted key (e.g. `lighting.intensity`, `distractors[1].shape`)
and the allowed values. A file may `extends = "other.toml"` (relative to itself): the parent is
loaded first and this file's tables are deep-merged over it (lists, and the `distractors` array,
are replaced whole); `name`, `label` and `description` are not inherited. A value error names the
file that set the value.

Ranges: any numeric knob may be a value or a range `[lo, hi]` (lo <= hi), sampled uniformly per
episode (integers inclusive). Vectors (colours, directions) are 3 such knobs.

Seeding (a contract: results depend on it). Episode i of a scenario with seed s uses
`np.random.default_rng([s, i])` for the task seed (`EpisodeSpec.seed`, first draw) and one
independent stream per group of knobs, `np.random.default_rng([s, i, k])`: k = 1 start, 2 target,
3 lighting, 4 background, 5 camera, 100 + g distractor group g. Every knob draws exactly once per
episode whether it is a value or a range, so two scenarios with the same seed (a condition that
`extends` nominal) share start positions, target settings and task seeds episode by episode and
differ only in the knobs they change: paired comparisons.

Start positions: `start.lateral = "taught"` cycles through the taught lateral offsets
(`sim.tasks.TAUGHT_LATERAL`) by episode index, `"unseen"` through the unseen ones between them
(`UNSEEN_LATERAL`), and `"taught+unseen"` makes every `unseen_every`-th episode (index % n == n - 1)
an unseen start and the others taught ones (n = 3: 20 taught + 10 unseen in 30 episodes, as in the
paper's distance study); a number or range gives a free lateral offset (`start_kind = "range"`).

Object placements: `target.placement` places the task's objects at a lateral offset from their
nominal place, independent of the start: `"taught"` cycles through `TAUGHT_PLACEMENT` once every
three episodes (so with taught starts, nine episodes cover the 3 × 3 grid the demonstrations use),
`"unseen"` through `UNSEEN_PLACEMENT`, `"taught+unseen"` makes every `unseen_every`-th block of three
an unseen placement, and a number or range gives a free offset (m). Drawn from its own stream
(k = 6), so adding it changes no other draw. Default 0.0: the nominal place.
"""
from __future__ import annotations

import json
from dataclasses import MISSING, asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from sim.tasks import TASK_NAMES

TASKS: tuple[str, ...] = tuple(TASK_NAMES)
SHAPES = ("box", "cylinder", "sphere")
LATERAL_MODES = ("taught", "unseen", "taught+unseen")
MOTIONS = ("static", "moving")
BACKGROUND_KINDS = ("none", "board")
TEXTURES = ("none", "checker", "stripes", "noise")
REGION_FRAMES = ("table", "target")
DEFAULT_HORIZON = 150
NOT_INHERITED = ("extends", "name", "label", "description")

# Allowed keys per table: the one list the loader, the docs test and error messages share.
SCENARIO_KEYS: dict[str, tuple[str, ...]] = {
    "": ("extends", "name", "label", "description", "task", "episodes", "seed", "horizon",
         "start", "target", "lighting", "distractors", "background", "camera"),
    "start": ("distance", "lateral", "lateral_jitter", "unseen_every"),
    "target": ("position_jitter", "yaw_jitter", "size_scale", "placement"),
    "lighting": ("intensity", "colour", "direction", "shadows"),
    "distractors[]": ("count", "shape", "size", "colour", "region", "clearance", "motion", "speed",
                      "amplitude", "probability"),
    "distractors[].region": ("x", "y", "frame"),
    "background": ("kind", "colour", "texture", "texture_colour", "texture_cells", "distance", "width",
                   "height"),
    "camera": ("noise_std",),
}
SWEEP_KEYS: dict[str, tuple[str, ...]] = {
    "": ("name", "description", "scenarios", "policies", "episodes"),
    "policies[]": ("name", "path") + TASKS,
}


class ScenarioError(ValueError):
    """A scenario or sweep file is unreadable or invalid. `file`, `key` (dotted, or None) and the
    message say where and what; str() is `FILE: KEY: MESSAGE`."""

    def __init__(self, file: str | Path, key: str | None, message: str) -> None:
        self.file, self.key, self.message = str(file), key, message
        super().__init__(f"{file}: {key}: {message}" if key else f"{file}: {message}")


# --------------------------------------------------------------------------------------------- knobs
@dataclass(frozen=True)
class Range:
    """A numeric knob: lo == hi for a fixed value. `sample` always draws once (see module docstring)."""

    lo: float
    hi: float

    def sample(self, rng: np.random.Generator) -> float:
        u = rng.random()
        return float(self.lo + (self.hi - self.lo) * u) if self.hi > self.lo else float(self.lo)

    def sample_int(self, rng: np.random.Generator) -> int:
        return int(rng.integers(int(self.lo), int(self.hi) + 1))


Vec3 = tuple[Range, Range, Range]


# ----------------------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class StartConfig:
    distance: Range = Range(0.5, 0.5)   # m behind the working pose, 0.5..1.5
    lateral: str = "taught"             # "taught" | "unseen" | "taught+unseen" | "range"
    lateral_range: Range | None = None  # m, when lateral == "range"
    lateral_jitter: Range = Range(0.0, 0.0)  # m, half-width of a uniform offset added to the start
    unseen_every: int = 3


@dataclass(frozen=True)
class TargetConfig:
    position_jitter: Range = Range(0.03, 0.03)  # m, half-width (the task draws the offset)
    yaw_jitter: Range = Range(0.2, 0.2)         # rad, half-width
    size_scale: Range = Range(1.0, 1.0)
    placement: str = "range"                      # "taught" | "unseen" | "taught+unseen" | "range"
    placement_range: Range = Range(0.0, 0.0)      # m, lateral object offset when placement == "range"
    unseen_every: int = 3


@dataclass(frozen=True)
class LightingConfig:
    intensity: Range = Range(1.0, 1.0)
    colour: Vec3 = (Range(1, 1), Range(1, 1), Range(1, 1))
    direction: Vec3 = (Range(0.4, 0.4), Range(0.3, 0.3), Range(1.0, 1.0))
    shadows: bool = False


@dataclass(frozen=True)
class RegionConfig:
    x: Range = Range(-0.25, 0.25)
    y: Range = Range(-0.4, 0.4)
    frame: str = "table"


@dataclass(frozen=True)
class DistractorConfig:
    count: Range = Range(1, 1)
    shapes: tuple[str, ...] = SHAPES
    size: Range = Range(0.05, 0.05)
    colour: Vec3 | None = None  # None: "random"
    region: RegionConfig = RegionConfig()
    clearance: float = 0.08
    motion: str = "static"
    speed: Range = Range(0.05, 0.05)
    amplitude: Range = Range(0.05, 0.05)
    probability: float = 1.0


@dataclass(frozen=True)
class BackgroundConfig:
    kind: str = "none"
    colour: Vec3 = (Range(0.1, 0.1), Range(0.25, 0.25), Range(0.8, 0.8))
    texture: str = "none"
    texture_colour: Vec3 = (Range(1, 1), Range(1, 1), Range(1, 1))
    texture_cells: int = 8
    distance: Range = Range(0.3, 0.3)
    width: Range = Range(2.0, 2.0)
    height: Range = Range(1.6, 1.6)


@dataclass(frozen=True)
class CameraConfig:
    noise_std: Range = Range(0.0, 0.0)


# ------------------------------------------------------------------------------- concrete episode
@dataclass(frozen=True)
class LightingSpec:
    intensity: float = 1.0
    colour: tuple[float, float, float] = (1.0, 1.0, 1.0)
    direction: tuple[float, float, float] = (0.4, 0.3, 1.0)  # from the scene towards the light (any length)
    shadows: bool = False


@dataclass(frozen=True)
class DistractorSpec:
    """One distractor. Position (x, y) in `frame` (table: the table frame; target: relative to the
    target's (x, y) in the table frame); `region_x/region_y` bound re-placement (sim.visual)."""

    shape: str
    size: float
    colour: tuple[float, float, float]
    x: float
    y: float
    yaw: float
    frame: str
    region_x: tuple[float, float]
    region_y: tuple[float, float]
    clearance: float
    motion: str
    speed: float       # m/s, peak speed of the oscillation (moving only)
    amplitude: float   # m, half the travel (moving only)
    heading: float     # rad, direction of travel in the table frame
    phase: float       # rad


@dataclass(frozen=True)
class BackgroundSpec:
    kind: str = "none"
    colour: tuple[float, float, float] = (0.1, 0.25, 0.8)
    texture: str = "none"
    texture_colour: tuple[float, float, float] = (1.0, 1.0, 1.0)
    texture_cells: int = 8
    texture_seed: int = 0
    distance: float = 0.3
    width: float = 2.0
    height: float = 1.6


@dataclass(frozen=True)
class EpisodeSpec:
    """Episode `episode` of scenario `scenario`, every value concrete. `seed` seeds the task's own
    randomization (sim.world.WorldConfig.seed). `task_config_kwargs()` builds a sim.tasks.TaskConfig."""

    scenario: str
    label: str
    task: str
    episode: int
    seed: int
    horizon: int
    start_distance: float
    lateral_offset: float
    start_kind: str   # "taught" | "unseen" | "range"
    start_index: int  # index into TAUGHT_LATERAL / UNSEEN_LATERAL, -1 for "range"
    position_jitter: float
    yaw_jitter: float
    size_scale: float
    lighting: LightingSpec = LightingSpec()
    distractors: tuple[DistractorSpec, ...] = ()
    background: BackgroundSpec = BackgroundSpec()
    camera_noise_std: float = 0.0
    placement: float = 0.0        # m, lateral offset of the task's objects from their nominal place
    placement_kind: str = "range"  # "taught" | "unseen" | "range"

    def task_config_kwargs(self) -> dict[str, Any]:
        return {"start_distance": self.start_distance, "lateral_offset": self.lateral_offset,
                "position_jitter": self.position_jitter, "yaw_jitter": self.yaw_jitter,
                "size_scale": self.size_scale, "object_offset": (0.0, self.placement)}

    def to_dict(self) -> dict[str, Any]:
        return _jsonable(asdict(self))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "EpisodeSpec":
        d = dict(d)
        d["lighting"] = _from_dict(LightingSpec, d.get("lighting", {}), "lighting")
        d["background"] = _from_dict(BackgroundSpec, d.get("background", {}), "background")
        d["distractors"] = tuple(_from_dict(DistractorSpec, x, f"distractors[{j}]")
                                 for j, x in enumerate(d.get("distractors", [])))
        return _from_dict(cls, d, "")


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x


def _from_dict(cls, d: dict, where: str):
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise ValueError(f"{cls.__name__}.from_dict: unknown key(s) {unknown} in {where or 'spec'}; allowed {sorted(names)}")
    missing = sorted(f.name for f in fields(cls) if f.name not in d and f.default is MISSING)
    if missing:
        raise ValueError(f"{cls.__name__}.from_dict: missing key(s) {missing} in {where or 'spec'}")
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


# --------------------------------------------------------------------------------------- scenario
@dataclass(frozen=True)
class Scenario:
    """A validated scenario file (with its `extends` chain resolved). See the module docstring."""

    path: Path
    name: str
    label: str
    description: str
    task: str
    episodes: int
    seed: int
    horizon: int
    start: StartConfig
    target: TargetConfig
    lighting: LightingConfig
    distractors: tuple[DistractorConfig, ...]
    background: BackgroundConfig
    camera: CameraConfig
    resolved_json: str = field(default="{}", compare=False, repr=False)

    def resolved(self) -> dict[str, Any]:
        """The merged TOML content (after `extends`), to be written beside a run."""
        return json.loads(self.resolved_json)

    def with_episodes(self, n: int) -> "Scenario":
        if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= 100_000:
            raise ScenarioError(self.path, "episodes", f"override {n!r} is not allowed; allowed: an integer in 1..100000")
        return replace(self, episodes=n)

    def episode_specs(self) -> list[EpisodeSpec]:
        return [self.episode(i) for i in range(self.episodes)]

    def episode(self, i: int) -> EpisodeSpec:
        """The concrete spec of episode i (0 <= i < episodes), a pure function of (seed, i) (studies.sampling)."""
        from studies.sampling import draw_episode

        return draw_episode(self, i)


def load_scenario(path: str | Path) -> Scenario:
    """Read, merge (`extends`) and validate a scenario file (studies.scenario_file). Raises ScenarioError."""
    from studies.scenario_file import load_scenario as load

    return load(path)


# ------------------------------------------------------------------------------------------ sweeps
# Sweep files (scenarios × policies) live in studies/sweep_file.py; these names stay importable from here.
_SWEEP_NAMES = ("PolicyRef", "Sweep", "load_sweep")


def __getattr__(name: str):
    if name in _SWEEP_NAMES:  # lazily: studies.sweep_file imports this module's validators
        import studies.sweep_file

        return getattr(studies.sweep_file, name)
    raise AttributeError(f"module 'studies.scenario' has no attribute {name!r}")
