"""Reading scenario files: TOML → merged table (`extends` chains, provenance) → a validated Scenario.

    scn = load_scenario("scenarios/place_coffee/low_light.toml")   # studies.scenario.load_scenario calls this

The schema (the dataclasses, SCENARIO_KEYS, ScenarioError) is studies.scenario; the rules (keys,
ranges, `extends`, which file an error names) are its module docstring and docs/scenarios.md. Sweep
files (studies.sweep_file) use the same readers and validators.
"""
from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

from dataio.errors import utf8_problem
from dataio.typed_toml import closest
from studies.scenario import (BACKGROUND_KINDS, DEFAULT_HORIZON, LATERAL_MODES, MOTIONS, NOT_INHERITED, REGION_FRAMES,
                              SCENARIO_KEYS, SHAPES, TASKS, TEXTURES, BackgroundConfig, CameraConfig, DistractorConfig,
                              LightingConfig, Range, RegionConfig, Scenario, ScenarioError, StartConfig, TargetConfig,
                              Vec3)

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]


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


def _check_keys(path: Path, raw: dict, schema: dict[str, tuple[str, ...]], section: str = "", key: str = "") -> None:
    """Reject unknown keys in `raw` (the table at schema `section`, dotted path `key`) and below."""
    allowed = schema[section]
    for k, v in raw.items():
        dotted = f"{key}.{k}" if key else k
        if k not in allowed:
            raise ScenarioError(path, dotted, f"unknown key; allowed: {', '.join(allowed)}{closest(k, allowed)}")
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
        hint = closest(v, allowed) if isinstance(v, str) else ""
        raise src.error(key, f"{_show(v)} is not allowed; allowed: {', '.join(map(repr, allowed))}{hint}")
    return v


def _typed(src: _Src, key: str, v: Any, typ: type, what: str) -> Any:
    if not isinstance(v, typ):
        raise src.error(key, f"expected {what}, got {_show(v)}")
    return v


def _table(src: _Src, key: str, v: Any) -> dict:
    return _typed(src, key, v, dict, "a table")


def _bool(src: _Src, key: str, v: Any) -> bool:
    return _typed(src, key, v, bool, "true or false")


def _string(src: _Src, key: str, v: Any) -> str:
    return _typed(src, key, v, str, "a string")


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


