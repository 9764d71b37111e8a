"""Reading scenario files: TOML → merged table (`extends` chains, provenance) → a validated Scenario.

    scn = load_scenario("scenarios/place_coffee/low_light.toml")   # studies.scenario.load_scenario calls this

The schema is studies.scenario: each table a dataclass whose type hints and field metadata say what
a file may write (knobs, ranges, choices); the project's one typed-TOML loader (dataio.typed_toml)
parses the merged table against it. This module adds what is particular to scenario files: the
`extends` chain, merged key by key while recording which file set each key, so that an error names
the file that set the bad value (`typed_toml.Origin`). The rules are docs/scenarios.md.
"""
from __future__ import annotations

import copy
import json
from dataclasses import replace
from pathlib import Path

from dataio.typed_toml import Origin, check_keys, from_table, read_toml, show
from studies.scenario import NOT_INHERITED, SCENARIO_KEYS, Scenario, ScenarioError


def read_file(path: Path, what: str) -> dict:
    """A scenario or sweep file parsed as TOML; ScenarioError naming it otherwise."""
    return read_toml(path, ScenarioError, what)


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
    """The file's table merged over its `extends` parents, and the file that set each dotted key."""
    real = path.resolve()
    if real in stack:
        chain = " -> ".join(str(p) for p in (*stack, real))
        raise ScenarioError(stack[-1], "extends", f"cycle: {chain}")
    raw = read_file(path, "scenario file")
    check_keys(raw, SCENARIO_KEYS[""], Origin(path), ScenarioError)  # each file's own keys, `extends` too
    base: dict = {}
    prov: dict[str, Path] = {}
    if "extends" in raw:
        ext = raw["extends"]
        if not isinstance(ext, str) or not ext:
            raise ScenarioError(path, "extends", f"expected a relative path string, got {show(ext)}")
        parent = path.parent / ext
        if not parent.is_file():
            raise ScenarioError(path, "extends", f"file not found: {parent}")
        base, prov = _load_chain(parent, (*stack, real))
        for k in NOT_INHERITED:
            base.pop(k, None)
            prov.pop(k, None)
    return _merge(base, {k: v for k, v in raw.items() if k != "extends"}, path, prov), prov


def load_scenario(path: str | Path) -> Scenario:
    """Read, merge (`extends`) and validate a scenario file. Raises ScenarioError."""
    path = Path(path)
    raw, prov = _load_chain(path, ())
    table = {"name": path.stem, **raw}  # the defaults that depend on the file: name, then label
    table.setdefault("label", table["name"])
    scn = from_table(Scenario, table, Origin(path, "", prov), ScenarioError, given={"path": path})
    return replace(scn, target=replace(scn.target, unseen_every=scn.start.unseen_every),
                   resolved_json=json.dumps({**raw, "name": scn.name}, sort_keys=True))
