"""Scenario and sweep files: the built-in studies load, bad files give clear errors, sampling is seeded."""
from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from studies.scenario import (
    SCENARIO_KEYS, SWEEP_KEYS, TASKS, EpisodeSpec, Scenario, ScenarioError, load_scenario, load_sweep,
)
from sim.tasks import TAUGHT_LATERAL, UNSEEN_LATERAL

ROOT = Path(__file__).resolve().parents[2]
SCEN = ROOT / "scenarios"
CONDITIONS = ("nominal", "visual_distractor", "low_light", "unseen_background", "distance_100", "distance_150")

MINIMAL = 'task = "place_coffee"\nepisodes = 4\nseed = 7\n'


def write(tmp_path: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    return tmp_path / next(iter(files))


# ------------------------------------------------------------------------------------- built-ins
@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("cond", CONDITIONS)
def test_builtin_scenarios_load_with_the_papers_conditions(task, cond):
    s = load_scenario(SCEN / task / f"{cond}.toml")
    assert s.task == task and s.name == cond
    assert s.episodes == (50 if cond == "nominal" else 30)
    assert s.seed == load_scenario(SCEN / task / "nominal.toml").seed  # paired with nominal
    assert s.horizon == {"distance_100": 200, "distance_150": 250}.get(cond, 150)
    specs = s.episode_specs()
    json.dumps([sp.to_dict() for sp in specs])  # JSON-serialisable
    assert {sp.start_distance for sp in specs} == {{"distance_100": 1.0, "distance_150": 1.5}.get(cond, 0.5)}
    kinds = [sp.start_kind for sp in specs]
    assert kinds.count("unseen") == s.episodes // 3 and set(kinds) == {"taught", "unseen"}
    lights = {sp.lighting.intensity for sp in specs}
    assert lights == ({0.5} if cond == "low_light" else {1.0})
    assert all((sp.background.kind == "board") == (cond == "unseen_background") for sp in specs)
    has_d = [bool(sp.distractors) for sp in specs]
    assert all(has_d) if cond == "visual_distractor" else not any(has_d)


def test_builtin_visual_distractors_include_moving_ones_in_some_episodes():
    specs = load_scenario(SCEN / "take_kettle" / "visual_distractor.toml").episode_specs()
    moving = [any(d.motion == "moving" for d in sp.distractors) for sp in specs]
    assert 5 <= sum(moving) <= 25  # probability 0.5 over 30 episodes
    assert all(2 <= sum(d.motion == "static" for d in sp.distractors) <= 3 for sp in specs)


VALIDATION = ("validation", "validation_distance_100", "validation_distance_150", "validation_disturbed")


@pytest.mark.parametrize("task", TASKS)
def test_validation_files_have_seeds_no_evaluation_file_uses(task):
    """Recipes are chosen on validation files: every task has the four, each with a seed of its own."""
    evaluation = {p.stem: load_scenario(p) for p in (SCEN / task).glob("*.toml") if not p.stem.startswith("validation")}
    eval_seeds = {s.seed for s in evaluation.values()}
    seeds = set()
    for name in VALIDATION:
        s = load_scenario(SCEN / task / f"{name}.toml")
        assert s.task == task and s.seed not in eval_seeds, name
        seeds.add(s.seed)
    assert len(seeds) == len(VALIDATION)  # and none shares another validation file's seed
    disturbed = load_scenario(SCEN / task / "validation_disturbed.toml").episode_specs()
    plain = load_scenario(SCEN / task / "validation.toml")
    assert all(sp.lighting.intensity not in (0.5, 1.0) and sp.background.kind == "board" and sp.distractors
               for sp in disturbed)  # disturbed, and not with low_light's intensity
    assert plain.start == load_scenario(SCEN / task / "validation_disturbed.toml").start


def test_builtin_sweeps_cover_the_papers_tables():
    t3 = load_sweep(SCEN / "sweeps" / "table3.toml")
    assert len(t3.scenarios) == 16 and sum(s.episodes for s in t3.scenarios) == 560  # as Table III
    assert {(s.task, s.name) for s in t3.scenarios} == {
        (t, c) for t in TASKS for c in ("nominal", "visual_distractor", "low_light", "unseen_background")}
    assert [p.name for p in t3.policies] == ["expert", "msa"]
    assert t3.policies[1].for_task("take_kettle") == "checkpoints/take_kettle/msa"  # shipped folder
    assert t3.policies[0].for_task("take_kettle") == "expert"
    t2 = load_sweep(SCEN / "sweeps" / "table2.toml")
    assert sorted(s.task for s in t2.scenarios) == sorted(TASKS) and all(s.episodes == 50 for s in t2.scenarios)
    dist = load_sweep(SCEN / "sweeps" / "distance.toml")
    assert {(s.task, s.start.distance.lo) for s in dist.scenarios} == {(t, d) for t in TASKS for d in (0.5, 1.0, 1.5)}
    abl = load_sweep(SCEN / "sweeps" / "ablations.toml")
    assert [p.name for p in abl.policies] == ["msa", "sa", "mono"]
    for task in {s.task for s in abl.scenarios}:   # every ablation it names is shipped
        assert all((SCEN.parent / p.for_task(task) / "checkpoint.json").exists() for p in abl.policies), task
    assert all(s.episodes == 30 for s in dist.scenarios)
    demo = load_sweep(SCEN / "sweeps" / "demo.toml")
    assert len(demo.scenarios) == 16 and all(s.episodes == 2 for s in demo.scenarios)
    ci = load_sweep(SCEN / "sweeps" / "ci.toml")
    assert len(ci.runs()) == 2 and ci.policies[0].name == "expert"


def test_every_builtin_sweep_loads_and_names_only_shipped_checkpoints():
    """A sweep file the docs quote must run from a fresh clone: it loads, and every checkpoint it names for
    a task it runs is a shipped folder (the expert and other named policies apart)."""
    sweeps = sorted((SCEN / "sweeps").glob("*.toml"))
    assert len(sweeps) >= 10
    for path in sweeps:
        sweep = load_sweep(path)
        for task in {s.task for s in sweep.scenarios}:
            for p in sweep.policies:
                ref = p.for_task(task)
                if ref and ref.startswith("checkpoints/"):
                    assert (SCEN.parent / ref / "checkpoint.json").exists(), (path.name, task, ref)


def test_docs_describe_every_key():
    doc = (ROOT / "docs" / "scenarios.md").read_text()
    for keys in (*SCENARIO_KEYS.values(), *SWEEP_KEYS.values()):
        for k in keys:
            if k not in TASKS:
                forms = (f"`{k}`", f"`[{k}]`", f"`[[{k}]]`", f"`region.{k}`")
                assert any(f in doc for f in forms), f"docs/scenarios.md does not describe key {k!r}"


# --------------------------------------------------------------------------------------- errors
BAD = [
    # (id, files (first is loaded), file named in the error, key, substrings of the message)
    ("unknown key", {"s.toml": MINIMAL + "[lightning]\nintensity = 0.5\n"}, "s.toml", "lightning",
     ["unknown key", "lighting", "did you mean 'lighting'"]),
    ("unknown nested key", {"s.toml": MINIMAL + "[start]\nspeed = 1.0\n"}, "s.toml", "start.speed",
     ["unknown key", "distance", "lateral"]),
    ("wrong type", {"s.toml": 'task = "place_coffee"\nepisodes = "50"\n'}, "s.toml", "episodes",
     ["expected an integer", "'50' (string)"]),
    ("wrong type bool", {"s.toml": MINIMAL + "[lighting]\nshadows = 1\n"}, "s.toml", "lighting.shadows",
     ["true or false"]),
    ("distance out of range", {"s.toml": MINIMAL + "[start]\ndistance = 2.0\n"}, "s.toml", "start.distance",
     ["out of range", "0.5..1.5"]),
    ("range hi < lo", {"s.toml": MINIMAL + "[start]\ndistance = [1.2, 0.8]\n"}, "s.toml", "start.distance",
     ["hi < lo", "[lo, hi]"]),
    ("range of three", {"s.toml": MINIMAL + "[lighting]\nintensity = [0.2, 0.4, 0.6]\n"}, "s.toml",
     "lighting.intensity", ["range [lo, hi]", "0.0..2.0"]),
    ("unknown task", {"s.toml": 'task = "make_tea"\nepisodes = 3\n'}, "s.toml", "task",
     ["'make_tea'", "'place_coffee'", "'retrieve_clothing'"]),
    ("bad lateral mode", {"s.toml": MINIMAL + '[start]\nlateral = "random"\n'}, "s.toml", "start.lateral",
     ["'taught'", "'unseen'", "'taught+unseen'"]),
    ("lateral out of range", {"s.toml": MINIMAL + "[start]\nlateral = [-0.9, 0.2]\n"}, "s.toml", "start.lateral",
     ["-0.5..0.5", "'taught+unseen'"]),
    ("extends missing file", {"s.toml": 'extends = "nope.toml"\nepisodes = 3\n'}, "s.toml", "extends",
     ["file not found", "nope.toml"]),
    ("extends cycle", {"a.toml": 'extends = "b.toml"\n' + MINIMAL, "b.toml": 'extends = "a.toml"\n'},
     "b.toml", "extends", ["cycle", "a.toml -> ", "b.toml -> ", "a.toml"]),
    ("self extends", {"a.toml": 'extends = "a.toml"\n' + MINIMAL}, "a.toml", "extends", ["cycle"]),
    ("bad colour length", {"s.toml": MINIMAL + "[lighting]\ncolour = [1.0, 0.5]\n"}, "s.toml", "lighting.colour",
     ["3 values", "got 2 values"]),
    ("colour component out of range", {"s.toml": MINIMAL + "[background]\ncolour = [0.1, 1.5, 0.2]\n"}, "s.toml",
     "background.colour[1]", ["out of range", "0.0..1.0"]),
    ("negative episodes", {"s.toml": 'task = "place_coffee"\nepisodes = -5\n'}, "s.toml", "episodes",
     ["out of range", "1..100000"]),
    ("unknown distractor shape", {"s.toml": MINIMAL + '[[distractors]]\nshape = "cone"\n'}, "s.toml",
     "distractors[0].shape", ["'cone'", "'box'", "'cylinder'", "'sphere'"]),
    ("unknown distractor key", {"s.toml": MINIMAL + '[[distractors]]\nshape = "box"\n[[distractors]]\ncolor = "random"\n'},
     "s.toml", "distractors[1].color", ["unknown key", "did you mean 'colour'"]),
    ("bad region frame", {"s.toml": MINIMAL + '[[distractors]]\nregion = { x = [0, 0.1], frame = "robot" }\n'},
     "s.toml", "distractors[0].region.frame", ["'table'", "'target'"]),
    ("integer count", {"s.toml": MINIMAL + "[[distractors]]\ncount = 1.5\n"}, "s.toml", "distractors[0].count",
     ["expected an integer"]),
    ("zero light direction", {"s.toml": MINIMAL + "[lighting]\ndirection = [0, 0, [-1, 1]]\n"}, "s.toml",
     "lighting.direction", ["zero vector"]),
    ("bad texture", {"s.toml": MINIMAL + '[background]\ntexture = "plaid"\n'}, "s.toml", "background.texture",
     ["'checker'", "'stripes'"]),
    ("missing task", {"s.toml": "episodes = 3\n"}, "s.toml", "task", ["required key is missing"]),
    ("bad TOML syntax", {"s.toml": 'task = "place_coffee"\nepisodes = 3\nseed = = 4\n'}, "s.toml", None,
     ["not valid TOML", "line 3"]),
    ("value error in the parent names the parent",
     {"child.toml": 'extends = "parent.toml"\nepisodes = 3\n', "parent.toml": MINIMAL + "[lighting]\nintensity = 3.0\n"},
     "parent.toml", "lighting.intensity", ["out of range", "0.0..2.0"]),
]


@pytest.mark.parametrize("files, where, key, parts", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_scenario_files_give_clear_errors(tmp_path, files, where, key, parts):
    path = write(tmp_path, files)
    with pytest.raises(ScenarioError) as ei:
        load_scenario(path)
    e = ei.value
    assert isinstance(e, ValueError)
    assert Path(e.file).name == where and e.key == key
    msg = str(e)
    assert msg.startswith(str(e.file)) and (key is None or f": {key}: " in msg)
    for p in parts:
        assert p in msg, f"{p!r} not in {msg!r}"


def test_unreadable_file_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError, match="missing.toml: scenario file not found"):
        load_scenario(tmp_path / "missing.toml")


# ------------------------------------------------------------------------------------- sampling
RANGES = MINIMAL + """
[start]
distance = [0.6, 1.4]
lateral = [-0.2, 0.2]
[target]
size_scale = [0.8, 1.2]
[lighting]
intensity = [0.3, 0.9]
colour = [[0.2, 0.8], 1.0, 1.0]
[camera]
noise_std = [1.0, 5.0]
[[distractors]]
count = [1, 4]
size = [0.03, 0.08]
region = { x = [-0.2, 0.2], y = [-0.3, 0.3] }
"""


def test_ranges_are_sampled_deterministically_and_differ_across_episodes(tmp_path):
    path = write(tmp_path, {"r.toml": RANGES.replace("episodes = 4", "episodes = 20")})
    a, b = load_scenario(path), load_scenario(path)
    specs = a.episode_specs()
    assert [s.to_dict() for s in specs] == [s.to_dict() for s in b.episode_specs()]
    for field_of in (lambda s: s.start_distance, lambda s: s.lateral_offset, lambda s: s.size_scale,
                     lambda s: s.lighting.intensity, lambda s: s.lighting.colour[0], lambda s: s.camera_noise_std,
                     lambda s: s.seed):
        assert len({field_of(s) for s in specs}) == len(specs)
    assert all(0.6 <= s.start_distance <= 1.4 and -0.2 <= s.lateral_offset <= 0.2 for s in specs)
    assert all(0.3 <= s.lighting.intensity <= 0.9 and 1.0 <= s.camera_noise_std <= 5.0 for s in specs)
    assert all(s.start_kind == "range" and s.start_index == -1 for s in specs)
    counts = [len(s.distractors) for s in specs]
    assert set(counts) <= {1, 2, 3, 4} and len(set(counts)) > 1
    for s in specs:
        for d in s.distractors:
            assert -0.2 <= d.x <= 0.2 and -0.3 <= d.y <= 0.3 and 0.03 <= d.size <= 0.08
    other = replace(a, seed=8)
    assert other.episode(0).start_distance != a.episode(0).start_distance


def test_fixed_values_are_exact(tmp_path):
    s = load_scenario(write(tmp_path, {"s.toml": MINIMAL + "[lighting]\ndirection = [0, 0, 2]\n"})).episode(1)
    assert s.lighting.direction == (0.0, 0.0, 2.0) and s.start_distance == 0.5 and s.size_scale == 1.0


def test_task_seed_and_streams_follow_the_documented_seeding(tmp_path):
    s = load_scenario(write(tmp_path, {"s.toml": RANGES}))
    assert s.episode(2).seed == int(np.random.default_rng([7, 2]).integers(0, 2**31 - 1))
    u = np.random.default_rng([7, 2, 1]).random()  # stream 1 = start; first draw = distance
    assert s.episode(2).start_distance == pytest.approx(0.6 + 0.8 * u)


def test_conditions_extending_nominal_are_paired_with_it():
    nominal = load_scenario(SCEN / "place_coffee" / "nominal.toml")
    for cond in ("visual_distractor", "low_light", "unseen_background"):
        other = load_scenario(SCEN / "place_coffee" / f"{cond}.toml")
        for i in range(other.episodes):
            a, b = nominal.episode(i), other.episode(i)
            assert a.seed == b.seed and a.task_config_kwargs() == b.task_config_kwargs()


def test_taught_and_unseen_starts_cycle_in_balance(tmp_path):
    base = MINIMAL.replace("episodes = 4", "episodes = 30")
    mixed = load_scenario(write(tmp_path, {"m.toml": base + '[start]\nlateral = "taught+unseen"\n'})).episode_specs()
    taught = [s for s in mixed if s.start_kind == "taught"]
    unseen = [s for s in mixed if s.start_kind == "unseen"]
    assert len(taught) == 20 and len(unseen) == 10  # the paper's 20 + 10
    assert [s.episode for s in unseen] == list(range(2, 30, 3))
    assert sorted(s.lateral_offset for s in taught) == sorted(TAUGHT_LATERAL[s.start_index] for s in taught)
    assert {s.lateral_offset for s in unseen} == set(UNSEEN_LATERAL)
    assert [sum(s.start_index == j for s in taught) for j in range(3)] == [7, 7, 6]
    only = load_scenario(write(tmp_path, {"u.toml": base + '[start]\nlateral = "unseen"\nlateral_jitter = 0.01\n'}))
    for s in only.episode_specs():
        assert s.start_kind == "unseen" and abs(s.lateral_offset - UNSEEN_LATERAL[s.start_index]) <= 0.01


def test_extends_deep_merges_and_does_not_inherit_names(tmp_path):
    parent = MINIMAL + """name = "base"
label = "Base"
horizon = 120
[lighting]
intensity = 0.8
colour = [1.0, 0.9, 0.8]
[[distractors]]
count = 2
shape = "box"
"""
    child = 'extends = "p.toml"\nepisodes = 9\n[lighting]\nintensity = 0.4\n[[distractors]]\ncount = 1\nshape = "sphere"\n'
    s = load_scenario(write(tmp_path, {"c.toml": child, "p.toml": parent}))
    assert (s.name, s.label, s.episodes, s.horizon, s.seed) == ("c", "c", 9, 120, 7)
    assert s.lighting.intensity.lo == 0.4 and s.lighting.colour[1].lo == 0.9  # sibling key kept
    assert len(s.distractors) == 1 and s.distractors[0].shapes == ("sphere",)  # arrays replaced whole
    assert s.resolved()["lighting"] == {"intensity": 0.4, "colour": [1.0, 0.9, 0.8]}
    assert "extends" not in s.resolved()


def test_episode_spec_round_trips_through_json():
    spec = load_scenario(SCEN / "open_microwave" / "visual_distractor.toml").episode(4)
    again = EpisodeSpec.from_dict(json.loads(json.dumps(spec.to_dict())))
    assert again == spec and again.distractors and isinstance(again.distractors[0].colour, tuple)
    bad = spec.to_dict() | {"colour": [1, 1, 1]}
    with pytest.raises(ValueError, match="unknown key"):
        EpisodeSpec.from_dict(bad)
    short = {k: v for k, v in spec.to_dict().items() if k != "seed"}
    with pytest.raises(ValueError, match="missing key"):
        EpisodeSpec.from_dict(short)


def test_episode_index_is_checked(tmp_path):
    s = load_scenario(write(tmp_path, {"s.toml": MINIMAL}))
    with pytest.raises(IndexError):
        s.episode(4)
    with pytest.raises(IndexError):
        s.episode(-1)
    assert s.with_episodes(10).episode(9).episode == 9


# ---------------------------------------------------------------------------------------- sweeps
def _sweep(tmp_path, body: str) -> Path:
    (tmp_path / "a").mkdir(exist_ok=True)
    (tmp_path / "a" / "nominal.toml").write_text(MINIMAL)
    (tmp_path / "a" / "low.toml").write_text('extends = "nominal.toml"\n[lighting]\nintensity = 0.5\n')
    (tmp_path / "b.toml").write_text('task = "take_kettle"\nepisodes = 3\n')
    p = tmp_path / "sw.toml"
    p.write_text(body)
    return p


def test_sweep_globs_policies_and_episode_override(tmp_path):
    sw = load_sweep(_sweep(tmp_path, 'scenarios = ["a/*.toml", "a/nominal.toml", "b.toml"]\nepisodes = 2\n'
                                     'policies = ["expert", { name = "m", path = "x.safetensors", take_kettle = "k.safetensors" }]\n'))
    assert [s.path.name for s in sw.scenarios] == ["low.toml", "nominal.toml", "b.toml"]  # sorted, deduplicated
    assert all(s.episodes == 2 for s in sw.scenarios) and sw.name == "sw"
    m = sw.policies[1]
    assert m.for_task("take_kettle") == "k.safetensors" and m.for_task("place_coffee") == "x.safetensors"
    assert len(sw.runs()) == 6


@pytest.mark.parametrize("body, key, part", [
    ('scenarios = ["none/*.toml"]\npolicies = ["expert"]\n', "scenarios[0]", "matches no file"),
    ('scenarios = ["b.toml"]\npolicies = [{ name = "m", place_coffee = "p.pt" }]\n', "policies[0]", "take_kettle"),
    ('scenarios = ["b.toml"]\npolicies = ["expert", "expert"]\n', "policies", "repeated: expert"),
    ('scenarios = ["b.toml"]\npolicies = [{ nmae = "m", path = "p" }]\n', "policies[0].nmae", "did you mean 'name'"),
    ('scenarios = ["b.toml"]\npolicies = []\n', "policies", "non-empty"),
    ('scenarios = "b.toml"\npolicies = ["expert"]\n', "scenarios", "non-empty list"),
    ('scenarios = ["b.toml"]\npolicies = ["expert"]\nepisodes = 0\n', "episodes", "out of range"),
    ('scenarios = ["b.toml"]\npolicies = ["expert"]\nrepeats = 2\n', "repeats", "unknown key"),
    ('scenarios = ["b.toml"]\n', "policies", "required"),
])
def test_bad_sweeps_give_clear_errors(tmp_path, body, key, part):
    with pytest.raises(ScenarioError) as ei:
        load_sweep(_sweep(tmp_path, body))
    assert ei.value.key == key and Path(ei.value.file).name == "sw.toml" and part in str(ei.value)


def test_a_bad_scenario_in_a_sweep_names_the_scenario_file(tmp_path):
    p = _sweep(tmp_path, 'scenarios = ["a/*.toml"]\npolicies = ["expert"]\n')
    (tmp_path / "a" / "low.toml").write_text('extends = "nominal.toml"\n[lighting]\nintensity = -1\n')
    with pytest.raises(ScenarioError, match=re.escape("low.toml: lighting.intensity")):
        load_sweep(p)
