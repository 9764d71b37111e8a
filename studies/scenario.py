"""Scenario and sweep files: evaluation conditions as data (TOML), validated when loaded — the schema.

Three files: this one (the typed schema: every table as a dataclass whose type hints and field
metadata are what the project's one TOML loader, dataio.typed_toml, parses — knobs, ranges,
choices; the allowed keys; the concrete EpisodeSpec), studies/scenario_file.py (reading and the
`extends` chain with its provenance) and studies/sampling.py (episode i → EpisodeSpec); sweep files
are studies/sweep_file.py.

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
import math
from dataclasses import MISSING, asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Annotated, Any, Literal, get_args

import numpy as np

from dataio.typed_toml import FileKeyError, Fields, OneOrMany, coerce, fail, item_where, options, show, table_keys
from sim.tasks import TASK_NAMES

TASKS: tuple[str, ...] = tuple(TASK_NAMES)
Shape = Literal["box", "cylinder", "sphere"]
SHAPES: tuple[str, ...] = get_args(Shape)
LATERAL_MODES = ("taught", "unseen", "taught+unseen")
MOTIONS = ("static", "moving")
BACKGROUND_KINDS = ("none", "board")
TEXTURES = ("none", "checker", "stripes", "noise")
REGION_FRAMES = ("table", "target")
DEFAULT_HORIZON = 150
NOT_INHERITED = ("extends", "name", "label", "description")
INTERNAL = {"internal": True}  # set by the loader, not read from files (dataio.typed_toml)


class ScenarioError(FileKeyError):
    """A scenario or sweep file is unreadable or invalid. `file`, `key` (dotted, or None) and the
    message say where and what; str() is `FILE: KEY: MESSAGE`."""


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


def _isnum(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


@dataclass(frozen=True)
class Knob:
    """How a file writes a knob (the parser of `Annotated[Range, Knob(lo, hi)]`, dataio.typed_toml):
    a value or a range [lo, hi] (lo <= hi), both ends within lo..hi → Range."""

    lo: float
    hi: float
    unit: str = ""
    integer: bool = False

    def describe(self, typ: Any = None) -> str:
        what = "an integer" if self.integer else "a number"
        return f"{what} or a range [lo, hi] within {self.lo}..{self.hi}{self.unit}"

    def _one(self, x: Any, where, error) -> float:
        if not (isinstance(x, int) if self.integer else _isnum(x)) or isinstance(x, bool):
            what = "an integer" if self.integer else "a number"
            raise fail(where, error, f"expected {what} in {self.lo}..{self.hi}{self.unit}, got {show(x)}")
        if not self.lo <= x <= self.hi:  # NaN too
            raise fail(where, error, f"{x} is out of range; allowed: {self.lo}..{self.hi}{self.unit}")
        return float(x)

    def parse(self, value: Any, typ: Any, where, error) -> Range:
        if isinstance(value, list) and len(value) == 2 and all(_isnum(x) for x in value):
            lo, hi = self._one(value[0], where, error), self._one(value[1], where, error)
            if hi < lo:
                raise fail(where, error, f"range [{value[0]}, {value[1]}] has hi < lo; write [lo, hi] with lo <= hi")
            return Range(lo, hi)
        if _isnum(value):
            x = self._one(value, where, error)
            return Range(x, x)
        raise fail(where, error, f"expected {self.describe()}, got {show(value)}")


@dataclass(frozen=True)
class Knobs3:
    """A vector of three knobs, `[x, y, z]` or `[r, g, b]` (`what`); `nonzero`: it may not hold (0, 0, 0)."""

    lo: float
    hi: float
    what: str
    nonzero: bool = False

    def describe(self, typ: Any = None) -> str:
        return f"3 values {self.what} (each {self.lo}..{self.hi} or a range [lo, hi])"

    def parse(self, value: Any, typ: Any, where, error) -> Vec3:
        if not isinstance(value, list) or len(value) != 3:
            n = f"{len(value)} values" if isinstance(value, list) else show(value)
            raise fail(where, error, f"expected {self.describe()}, got {n}")
        knob = Knob(self.lo, self.hi)
        vec = tuple(knob.parse(x, Range, item_where(where, j), error) for j, x in enumerate(value))
        if self.nonzero and all(r.lo <= 0.0 <= r.hi for r in vec):
            raise fail(where, error, "must not contain the zero vector (a direction towards the light)")
        return vec  # type: ignore[return-value]


RGB = Knobs3(0.0, 1.0, "[r, g, b]")


@dataclass(frozen=True)
class RandomOrRGB:
    """A distractor colour: "random" (→ None, drawn per episode) or [r, g, b] knobs."""

    def describe(self, typ: Any = None) -> str:
        return '"random" or [r, g, b] in 0..1'

    def parse(self, value: Any, typ: Any, where, error) -> Vec3 | None:
        if value == "random":
            return None
        if isinstance(value, str):
            raise fail(where, error, f"{value!r} is not allowed; allowed: {self.describe()}")
        return RGB.parse(value, typ, where, error)


@dataclass(frozen=True)
class ModeOrRange:
    """`start.lateral` / `target.placement`: one of LATERAL_MODES, or a value / range within ±limit m (the
    mode "range"). Sets `mode_field` and `range_field` (to `for_mode` when a mode is named)."""

    mode_field: str
    limit: float
    range_field: str
    for_mode: Range | None

    def describe(self, typ: Any = None) -> str:
        return f"{options(LATERAL_MODES)}, a number or a range [lo, hi] within -{self.limit}..{self.limit} m"

    def parse(self, value: Any, typ: Any, where, error) -> Fields:
        if isinstance(value, str):
            mode = coerce(value, Literal[LATERAL_MODES], where, error)
            return Fields({self.mode_field: mode, self.range_field: self.for_mode})
        if not (_isnum(value) or isinstance(value, list)):
            raise fail(where, error, f"{show(value)} is not allowed; allowed: {self.describe()}")
        try:
            knob = Knob(-self.limit, self.limit, " m").parse(value, Range, where, error)
        except error as e:
            raise fail(where, error, f"{getattr(e, 'message', e)}; or one of {options(LATERAL_MODES)}") from None
        return Fields({self.mode_field: "range", self.range_field: knob})


def _in(lo: float, hi: float, unit: str = "") -> dict:
    """Field metadata: a plain number in lo..hi (not a knob)."""
    return {"ge": lo, "le": hi, "unit": unit}


# ----------------------------------------------------------------------------------- configuration
# Each table of a scenario file is one of these; its type hints and metadata are the schema the loader
# (dataio.typed_toml via studies.scenario_file) reads; the defaults are those of a key left out.
@dataclass(frozen=True)
class StartConfig:
    distance: Annotated[Range, Knob(0.5, 1.5, " m")] = Range(0.5, 0.5)  # m behind the working pose
    lateral: Annotated[str, ModeOrRange("lateral", 0.5, "lateral_range", None)] = "taught"  # LATERAL_MODES | "range"
    lateral_range: Range | None = field(default=None, metadata=INTERNAL)  # m, when lateral == "range"
    lateral_jitter: Annotated[Range, Knob(0.0, 0.1, " m")] = Range(0.0, 0.0)  # m, half-width, added to the start
    unseen_every: int = field(default=3, metadata=_in(2, 100))


@dataclass(frozen=True)
class TargetConfig:
    position_jitter: Annotated[Range, Knob(0.0, 0.2, " m")] = Range(0.03, 0.03)  # m, half-width (the task draws)
    yaw_jitter: Annotated[Range, Knob(0.0, math.pi, " rad")] = Range(0.2, 0.2)  # rad, half-width
    size_scale: Annotated[Range, Knob(0.5, 2.0)] = Range(1.0, 1.0)
    placement: Annotated[str, ModeOrRange("placement", 0.1, "placement_range", Range(0.0, 0.0))] = "range"
    placement_range: Range = field(default=Range(0.0, 0.0), metadata=INTERNAL)  # m, when placement == "range"
    unseen_every: int = field(default=3, metadata=INTERNAL)  # start.unseen_every, copied by the loader


@dataclass(frozen=True)
class LightingConfig:
    intensity: Annotated[Range, Knob(0.0, 2.0, " (1.0 nominal, 0.5 half)")] = Range(1.0, 1.0)
    colour: Annotated[Vec3, RGB] = (Range(1.0, 1.0), Range(1.0, 1.0), Range(1.0, 1.0))
    direction: Annotated[Vec3, Knobs3(-10.0, 10.0, "[x, y, z]", nonzero=True)] = (
        Range(0.4, 0.4), Range(0.3, 0.3), Range(1.0, 1.0))
    shadows: bool = False


@dataclass(frozen=True)
class RegionConfig:
    x: Annotated[Range, Knob(-2.0, 2.0, " m")] = Range(-0.25, 0.25)
    y: Annotated[Range, Knob(-2.0, 2.0, " m")] = Range(-0.4, 0.4)
    frame: str = field(default="table", metadata={"choices": REGION_FRAMES})


@dataclass(frozen=True)
class DistractorConfig:
    count: Annotated[Range, Knob(0, 20, integer=True)] = Range(1.0, 1.0)
    shapes: Annotated[tuple[Shape, ...], OneOrMany()] = field(default=SHAPES, metadata={"key": "shape"})
    size: Annotated[Range, Knob(0.01, 0.3, " m")] = Range(0.05, 0.05)
    colour: Annotated[Vec3 | None, RandomOrRGB()] = None  # None: "random"
    region: RegionConfig = RegionConfig()
    clearance: float = field(default=0.08, metadata=_in(0.0, 1.0, " m"))
    motion: str = field(default="static", metadata={"choices": MOTIONS})
    speed: Annotated[Range, Knob(0.0, 1.0, " m/s")] = Range(0.05, 0.05)
    amplitude: Annotated[Range, Knob(0.0, 0.5, " m")] = Range(0.05, 0.05)
    probability: float = field(default=1.0, metadata=_in(0.0, 1.0))


@dataclass(frozen=True)
class BackgroundConfig:
    kind: str = field(default="none", metadata={"choices": BACKGROUND_KINDS})
    colour: Annotated[Vec3, RGB] = (Range(0.1, 0.1), Range(0.25, 0.25), Range(0.8, 0.8))
    texture: str = field(default="none", metadata={"choices": TEXTURES})
    texture_colour: Annotated[Vec3, RGB] = (Range(1.0, 1.0), Range(1.0, 1.0), Range(1.0, 1.0))
    texture_cells: int = field(default=8, metadata=_in(1, 64))
    distance: Annotated[Range, Knob(0.0, 3.0, " m")] = Range(0.3, 0.3)
    width: Annotated[Range, Knob(0.1, 6.0, " m")] = Range(2.0, 2.0)
    height: Annotated[Range, Knob(0.1, 3.0, " m")] = Range(1.6, 1.6)


@dataclass(frozen=True)
class CameraConfig:
    noise_std: Annotated[Range, Knob(0.0, 64.0, " (uint8 levels)")] = Range(0.0, 0.0)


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
@dataclass(frozen=True, kw_only=True)
class Scenario:
    """A validated scenario file (with its `extends` chain resolved). See the module docstring."""

    path: Path = field(metadata=INTERNAL)
    name: str        # default: the file's stem
    label: str       # default: the name
    description: str = ""
    task: str = field(metadata={"choices": TASKS})
    episodes: int = field(metadata=_in(1, 100_000))
    seed: int = field(default=0, metadata=_in(0, 2**63 - 1))
    horizon: int = field(default=DEFAULT_HORIZON, metadata=_in(1, 100_000))
    start: StartConfig = StartConfig()
    target: TargetConfig = TargetConfig()
    lighting: LightingConfig = LightingConfig()
    distractors: Annotated[tuple[DistractorConfig, ...], OneOrMany()] = ()  # a table or [[distractors]]
    background: BackgroundConfig = BackgroundConfig()
    camera: CameraConfig = CameraConfig()
    resolved_json: str = field(default="{}", compare=False, repr=False, metadata=INTERNAL)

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


# Allowed keys per table, from the schema above: what the docs test and error messages list.
SCENARIO_KEYS: dict[str, tuple[str, ...]] = {
    "": ("extends", *table_keys(Scenario)), "start": table_keys(StartConfig), "target": table_keys(TargetConfig),
    "lighting": table_keys(LightingConfig), "distractors[]": table_keys(DistractorConfig),
    "distractors[].region": table_keys(RegionConfig), "background": table_keys(BackgroundConfig),
    "camera": table_keys(CameraConfig),
}


def load_scenario(path: str | Path) -> Scenario:
    """Read, merge (`extends`) and validate a scenario file (studies.scenario_file). Raises ScenarioError."""
    from studies.scenario_file import load_scenario as load

    return load(path)


# ------------------------------------------------------------------------------------------ sweeps
# Sweep files (scenarios × policies) live in studies/sweep_file.py; these names stay importable from here.
_SWEEP_NAMES = ("PolicyRef", "Sweep", "load_sweep", "SWEEP_KEYS")


def __getattr__(name: str):
    if name in _SWEEP_NAMES:  # lazily: studies.sweep_file imports this module
        import studies.sweep_file

        return getattr(studies.sweep_file, name)
    raise AttributeError(f"module 'studies.scenario' has no attribute {name!r}")
