"""Scenario and sweep files: evaluation conditions as data (TOML), validated when loaded.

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

import copy
import difflib
import json
import math
from dataclasses import MISSING, asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from dataio.errors import utf8_problem
from sim.tasks import TASK_NAMES, TAUGHT_LATERAL, TAUGHT_PLACEMENT, UNSEEN_LATERAL, UNSEEN_PLACEMENT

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
_STREAM = {"start": 1, "target": 2, "lighting": 3, "background": 4, "camera": 5, "placement": 6, "distractors": 100}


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


def _sample3(v: Vec3, rng: np.random.Generator) -> tuple[float, float, float]:
    return (v[0].sample(rng), v[1].sample(rng), v[2].sample(rng))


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
        """The concrete spec of episode i (0 <= i < episodes), a pure function of (seed, i)."""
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


# ------------------------------------------------------------------------------ reading and merging
def _read_toml(path: Path) -> dict[str, Any]:
    try:
        data = path.read_bytes()
    except OSError as e:
        raise ScenarioError(path, None, f"cannot read: {e.strerror or e}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError(path, None, utf8_problem(data, e)) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:  # the message carries "(at line L, column C)"
        raise ScenarioError(path, None, f"invalid TOML: {e}") from None


def _close(key: str, allowed: tuple[str, ...]) -> str:
    m = difflib.get_close_matches(key, allowed, n=1)
    return f" (did you mean {m[0]!r}?)" if m else ""


def _check_keys(path: Path, raw: dict, schema: dict[str, tuple[str, ...]], section: str = "", key: str = "") -> None:
    """Reject unknown keys in `raw` (the table at schema `section`, dotted path `key`) and below."""
    allowed = schema[section]
    for k, v in raw.items():
        dotted = f"{key}.{k}" if key else k
        if k not in allowed:
            raise ScenarioError(path, dotted, f"unknown key; allowed: {', '.join(allowed)}{_close(k, allowed)}")
        sub = f"{section}.{k}" if section else k
        if sub in schema and isinstance(v, dict):
            _check_keys(path, v, schema, sub, dotted)
        elif sub + "[]" in schema:
            items = [v] if isinstance(v, dict) else v if isinstance(v, list) else []
            for j, item in enumerate(items):
                if isinstance(item, dict):
                    _check_keys(path, item, schema, sub + "[]", f"{dotted}[{j}]")


def _merge(base: dict, over: dict, file: Path, prov: dict[str, Path], prefix: str = "") -> dict:
    """Deep-merge `over` into a copy of `base`; record in `prov` which file set each leaf."""
    out = dict(base)
    for k, v in over.items():
        dotted = prefix + k
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v, file, prov, dotted + ".")
        else:
            out[k] = copy.deepcopy(v)
            for p in [p for p in prov if p.startswith(dotted + ".") or p.startswith(dotted + "[")]:
                del prov[p]
            prov[dotted] = file
            if isinstance(v, dict):
                _merge({}, v, file, prov, dotted + ".")
    return out


def _load_chain(path: Path, stack: tuple[Path, ...]) -> tuple[dict, dict[str, Path]]:
    real = path.resolve()
    if real in stack:
        chain = " -> ".join(str(p) for p in (*stack, real))
        raise ScenarioError(stack[-1], "extends", f"cycle: {chain}")
    raw = _read_toml(path)
    _check_keys(path, raw, SCENARIO_KEYS)
    base: dict = {}
    prov: dict[str, Path] = {}
    if "extends" in raw:
        ext = raw["extends"]
        if not isinstance(ext, str) or not ext:
            raise ScenarioError(path, "extends", f"expected a relative path string, got {_show(ext)}")
        parent = path.parent / ext
        if not parent.is_file():
            raise ScenarioError(path, "extends", f"file not found: {parent}")
        base, prov = _load_chain(parent, (*stack, real))
        for k in NOT_INHERITED:
            base.pop(k, None)
            prov.pop(k, None)
    return _merge(base, {k: v for k, v in raw.items() if k != "extends"}, path, prov), prov


# ------------------------------------------------------------------------------ typed validation
class _Src:
    """Turns a dotted key into an error naming the file that set it."""

    def __init__(self, path: Path, prov: dict[str, Path]) -> None:
        self.path, self.prov = path, prov

    def error(self, key: str, message: str) -> ScenarioError:
        k = key
        while k:
            if k in self.prov:
                return ScenarioError(self.prov[k], key, message)
            cut = max(k.rfind("."), k.rfind("["))
            k = k[:cut] if cut > 0 else ""
        return ScenarioError(self.path, key, message)


def _show(v: Any) -> str:
    kind = {bool: "boolean", int: "integer", float: "number", str: "string", list: "list", dict: "table"}
    return f"{v!r} ({kind.get(type(v), type(v).__name__)})"


def _isnum(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _number(src: _Src, key: str, v: Any, lo: float, hi: float, unit: str = "") -> float:
    if not _isnum(v):
        raise src.error(key, f"expected a number in {lo}..{hi}{unit}, got {_show(v)}")
    x = float(v)
    if not (math.isfinite(x) and lo <= x <= hi):
        raise src.error(key, f"{v} is out of range; allowed {lo}..{hi}{unit}")
    return x


def _integer(src: _Src, key: str, v: Any, lo: int, hi: int) -> int:
    if not isinstance(v, int) or isinstance(v, bool):
        raise src.error(key, f"expected an integer in {lo}..{hi}, got {_show(v)}")
    if not lo <= v <= hi:
        raise src.error(key, f"{v} is out of range; allowed {lo}..{hi}")
    return v


def _knob(src: _Src, key: str, v: Any, lo: float, hi: float, unit: str = "", integer: bool = False) -> Range:
    """A value or a range [lo, hi] within the allowed bounds."""
    one = (lambda x, k: float(_integer(src, k, x, int(lo), int(hi)))) if integer else \
          (lambda x, k: _number(src, k, x, lo, hi, unit))
    if isinstance(v, list) and len(v) == 2 and all(_isnum(x) for x in v):
        a, b = one(v[0], key), one(v[1], key)
        if b < a:
            raise src.error(key, f"range [{v[0]}, {v[1]}] has hi < lo; write [lo, hi] with lo <= hi")
        return Range(a, b)
    if _isnum(v):
        x = one(v, key)
        return Range(x, x)
    what = "an integer" if integer else "a number"
    raise src.error(key, f"expected {what} or a range [lo, hi] within {lo}..{hi}{unit}, got {_show(v)}")


def _vec3(src: _Src, key: str, v: Any, lo: float, hi: float, what: str) -> Vec3:
    if not isinstance(v, list) or len(v) != 3:
        n = f"{len(v)} values" if isinstance(v, list) else _show(v)
        raise src.error(key, f"expected 3 values {what} (each {lo}..{hi} or a range [lo, hi]), got {n}")
    return tuple(_knob(src, f"{key}[{j}]", x, lo, hi) for j, x in enumerate(v))  # type: ignore[return-value]


def _choice(src: _Src, key: str, v: Any, allowed: tuple[str, ...]) -> str:
    if not isinstance(v, str) or v not in allowed:
        hint = _close(v, allowed) if isinstance(v, str) else ""
        raise src.error(key, f"{_show(v)} is not allowed; allowed: {', '.join(map(repr, allowed))}{hint}")
    return v


def _table(src: _Src, key: str, v: Any) -> dict:
    if not isinstance(v, dict):
        raise src.error(key, f"expected a table, got {_show(v)}")
    return v


def _bool(src: _Src, key: str, v: Any) -> bool:
    if not isinstance(v, bool):
        raise src.error(key, f"expected true or false, got {_show(v)}")
    return v


def _string(src: _Src, key: str, v: Any) -> str:
    if not isinstance(v, str):
        raise src.error(key, f"expected a string, got {_show(v)}")
    return v


def _mode_or_range(src: _Src, key: str, v: Any, limit: float) -> tuple[str, Range | None]:
    """One of LATERAL_MODES, or a value / range within ±limit m → ("range", Range)."""
    if isinstance(v, str):
        return _choice(src, key, v, LATERAL_MODES), None
    if _isnum(v) or isinstance(v, list):
        try:
            return "range", _knob(src, key, v, -limit, limit, " m")
        except ScenarioError as e:
            raise src.error(key, f"{e.message}; or one of {', '.join(map(repr, LATERAL_MODES))}") from None
    raise src.error(key, f"{_show(v)} is not allowed; allowed: {', '.join(map(repr, LATERAL_MODES))}, "
                         f"a number or a range [lo, hi] within -{limit}..{limit} m")


def _parse_start(src: _Src, t: dict) -> StartConfig:
    lateral, lat_range = _mode_or_range(src, "start.lateral", t.get("lateral", "taught"), 0.5)
    return StartConfig(
        distance=_knob(src, "start.distance", t.get("distance", 0.5), 0.5, 1.5, " m"),
        lateral=lateral, lateral_range=lat_range,
        lateral_jitter=_knob(src, "start.lateral_jitter", t.get("lateral_jitter", 0.0), 0.0, 0.1, " m"),
        unseen_every=_integer(src, "start.unseen_every", t.get("unseen_every", 3), 2, 100))


def _parse_distractor(src: _Src, key: str, t: dict) -> DistractorConfig:
    shape = t.get("shape", list(SHAPES))
    shapes = tuple(shape) if isinstance(shape, list) and shape else (shape,)
    for j, s in enumerate(shapes):
        _choice(src, f"{key}.shape" + (f"[{j}]" if isinstance(shape, list) else ""), s, SHAPES)
    colour = t.get("colour", "random")
    if colour != "random":
        if isinstance(colour, str):
            raise src.error(f"{key}.colour", f"{colour!r} is not allowed; allowed: \"random\" or [r, g, b] in 0..1")
        colour = _vec3(src, f"{key}.colour", colour, 0.0, 1.0, "[r, g, b]")
    r = _table(src, f"{key}.region", t.get("region", {}))
    region = RegionConfig(
        x=_knob(src, f"{key}.region.x", r.get("x", [-0.25, 0.25]), -2.0, 2.0, " m"),
        y=_knob(src, f"{key}.region.y", r.get("y", [-0.4, 0.4]), -2.0, 2.0, " m"),
        frame=_choice(src, f"{key}.region.frame", r.get("frame", "table"), REGION_FRAMES))
    return DistractorConfig(
        count=_knob(src, f"{key}.count", t.get("count", 1), 0, 20, integer=True),
        shapes=shapes, size=_knob(src, f"{key}.size", t.get("size", 0.05), 0.01, 0.3, " m"),
        colour=None if colour == "random" else colour, region=region,
        clearance=_number(src, f"{key}.clearance", t.get("clearance", 0.08), 0.0, 1.0, " m"),
        motion=_choice(src, f"{key}.motion", t.get("motion", "static"), MOTIONS),
        speed=_knob(src, f"{key}.speed", t.get("speed", 0.05), 0.0, 1.0, " m/s"),
        amplitude=_knob(src, f"{key}.amplitude", t.get("amplitude", 0.05), 0.0, 0.5, " m"),
        probability=_number(src, f"{key}.probability", t.get("probability", 1.0), 0.0, 1.0))


def _parse_scenario(path: Path, raw: dict, prov: dict[str, Path]) -> Scenario:
    src = _Src(path, prov)
    for req in ("task", "episodes"):
        if req not in raw:
            raise ScenarioError(path, req, "required key is missing (set it here or in the file this one extends)")
    name = _string(src, "name", raw.get("name", path.stem))
    start = _parse_start(src, _table(src, "start", raw.get("start", {})))
    tt = _table(src, "target", raw.get("target", {}))
    placement, placement_range = _mode_or_range(src, "target.placement", tt.get("placement", 0.0), 0.1)
    target = TargetConfig(
        position_jitter=_knob(src, "target.position_jitter", tt.get("position_jitter", 0.03), 0.0, 0.2, " m"),
        yaw_jitter=_knob(src, "target.yaw_jitter", tt.get("yaw_jitter", 0.2), 0.0, math.pi, " rad"),
        size_scale=_knob(src, "target.size_scale", tt.get("size_scale", 1.0), 0.5, 2.0),
        placement=placement, placement_range=placement_range or Range(0.0, 0.0), unseen_every=start.unseen_every)
    lt = _table(src, "lighting", raw.get("lighting", {}))
    direction = _vec3(src, "lighting.direction", lt.get("direction", [0.4, 0.3, 1.0]), -10.0, 10.0, "[x, y, z]")
    if all(r.lo <= 0.0 <= r.hi for r in direction):
        raise src.error("lighting.direction", "must not contain the zero vector (a direction towards the light)")
    lighting = LightingConfig(
        intensity=_knob(src, "lighting.intensity", lt.get("intensity", 1.0), 0.0, 2.0, " (1.0 nominal, 0.5 half)"),
        colour=_vec3(src, "lighting.colour", lt.get("colour", [1.0, 1.0, 1.0]), 0.0, 1.0, "[r, g, b]"),
        direction=direction, shadows=_bool(src, "lighting.shadows", lt.get("shadows", False)))
    draw = raw.get("distractors", [])
    items = [draw] if isinstance(draw, dict) else draw
    if not isinstance(items, list):
        raise src.error("distractors", f"expected a table or an array of tables ([[distractors]]), got {_show(draw)}")
    distractors = tuple(_parse_distractor(src, f"distractors[{j}]", _table(src, f"distractors[{j}]", t))
                        for j, t in enumerate(items))
    bt = _table(src, "background", raw.get("background", {}))
    background = BackgroundConfig(
        kind=_choice(src, "background.kind", bt.get("kind", "none"), BACKGROUND_KINDS),
        colour=_vec3(src, "background.colour", bt.get("colour", [0.1, 0.25, 0.8]), 0.0, 1.0, "[r, g, b]"),
        texture=_choice(src, "background.texture", bt.get("texture", "none"), TEXTURES),
        texture_colour=_vec3(src, "background.texture_colour", bt.get("texture_colour", [1.0, 1.0, 1.0]), 0.0, 1.0, "[r, g, b]"),
        texture_cells=_integer(src, "background.texture_cells", bt.get("texture_cells", 8), 1, 64),
        distance=_knob(src, "background.distance", bt.get("distance", 0.3), 0.0, 3.0, " m"),
        width=_knob(src, "background.width", bt.get("width", 2.0), 0.1, 6.0, " m"),
        height=_knob(src, "background.height", bt.get("height", 1.6), 0.1, 3.0, " m"))
    ct = _table(src, "camera", raw.get("camera", {}))
    return Scenario(
        path=path, name=name, label=_string(src, "label", raw.get("label", name)),
        description=_string(src, "description", raw.get("description", "")),
        task=_choice(src, "task", raw["task"], TASKS),
        episodes=_integer(src, "episodes", raw["episodes"], 1, 100_000),
        seed=_integer(src, "seed", raw.get("seed", 0), 0, 2**63 - 1),
        horizon=_integer(src, "horizon", raw.get("horizon", DEFAULT_HORIZON), 1, 100_000),
        start=start, target=target, lighting=lighting, distractors=distractors, background=background,
        camera=CameraConfig(noise_std=_knob(src, "camera.noise_std", ct.get("noise_std", 0.0), 0.0, 64.0, " (uint8 levels)")),
        resolved_json=json.dumps({**raw, "name": name}, sort_keys=True))


def load_scenario(path: str | Path) -> Scenario:
    """Read, merge (`extends`) and validate a scenario file. Raises ScenarioError."""
    path = Path(path)
    raw, prov = _load_chain(path, ())
    return _parse_scenario(path, raw, prov)


# ------------------------------------------------------------------------------------------ sweeps
# Sweep files (scenarios × policies) live in studies/sweep_file.py; these names stay importable from here.
_SWEEP_NAMES = ("PolicyRef", "Sweep", "load_sweep")


def __getattr__(name: str):
    if name in _SWEEP_NAMES:  # lazily: studies.sweep_file imports this module's validators
        import studies.sweep_file

        return getattr(studies.sweep_file, name)
    raise AttributeError(f"module 'studies.scenario' has no attribute {name!r}")
