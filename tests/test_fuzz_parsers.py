"""Fuzz every parser of a user's file: seeded mutations of a valid file (truncation, bit flips, junk,
wrong types, huge values, NaN/inf, missing and unknown keys) may be accepted or rejected, but a
rejection is always the parser's own one-line validation error — never another exception.

Each test is bounded by a case count and a time budget (BUDGET_S), seeded, and asserts that it ran
enough cases and that the valid file still parses (so a parser that rejects everything fails too).
"""
from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from badinput import NOMINAL, ROOT, SHIPPED_CKPT, episode, record
from fuzzing import byte_mutations, dump_toml, fuzz, tree_mutations

BUDGET_S = 3.0
N = 300          # per kind of mutation (tree, bytes); the time budget usually ends a test first
MIN_TRIED = 30   # enough cases to mean something even on a loaded machine
SEED = 13


def _check(tried: int, rejected: int, failures: list[str], min_tried: int = MIN_TRIED) -> None:
    assert tried >= min_tried, f"only {tried} cases ran in the time budget"
    assert rejected >= 1, "no mutated input was rejected: the fuzzer does not reach the validation"
    assert not failures, f"{len(failures)} of {tried} inputs escaped validation, e.g.:\n" + "\n".join(failures[:5])


def _mixed(tree, serialize, rng, n=N):
    """Alternate structured mutations (serialized) and byte mutations of the valid file."""
    good = serialize(tree)
    trees, raw = tree_mutations(tree, rng, n), byte_mutations(good, rng, n)
    for t, b in zip(trees, raw):
        try:
            yield serialize(t)
        except (TypeError, ValueError):  # a value the format cannot hold (None in TOML)
            pass
        yield b


def _toml(tree) -> bytes:
    return dump_toml(tree).encode()


def _file_parser(tmp_path: Path, name: str, parse):
    path = tmp_path / name

    def run(data: bytes):
        path.write_bytes(data)
        return parse(path)
    return run


# ------------------------------------------------------------------------------------ scenario
def test_fuzz_scenario(tmp_path):
    from studies.scenario import ScenarioError, load_scenario

    tree = json.loads(load_scenario(ROOT / "scenarios" / "take_kettle" / "visual_distractor.toml").resolved_json)
    tree["distractors"] = tree["distractors"][0]  # one [distractors] table (dump_toml writes top-level tables)

    def parse(path):
        scn = load_scenario(path)
        scn.episode(0), scn.episode(scn.episodes - 1)  # sampling a valid scenario never fails

    run = _file_parser(tmp_path, "s.toml", parse)
    run(_toml(tree))
    _check(*fuzz(run, _mixed(tree, _toml, np.random.default_rng(SEED)), (ScenarioError,), BUDGET_S))


def test_fuzz_sweep(tmp_path):
    from studies.scenario import ScenarioError, load_sweep

    tree = {"name": "f", "description": "d", "scenarios": [str(NOMINAL), str(ROOT / "scenarios/place_coffee/*.toml")],
            "episodes": 2, "policies": ["expert", str(SHIPPED_CKPT)]}
    run = _file_parser(tmp_path, "sw.toml", load_sweep)
    run(_toml(tree))
    _check(*fuzz(run, _mixed(tree, _toml, np.random.default_rng(SEED)), (ScenarioError,), BUDGET_S))


# ------------------------------------------------------------------------------ training config
def test_fuzz_training_config(tmp_path):
    from msarnn.config import ConfigError, cpu_recipe, resolve_config
    from msarnn.config_io import config_to_dict

    tree = config_to_dict(cpu_recipe())
    run = _file_parser(tmp_path, "c.toml", lambda p: resolve_config(None, p, default_recipe="cpu"))
    run(_toml(tree))
    _check(*fuzz(run, _mixed(tree, _toml, np.random.default_rng(SEED)), (ConfigError,), BUDGET_S))


# ------------------------------------------------------------------------- robot config, calibration
def test_fuzz_robot_config(tmp_path):
    from robot_hal.real_driver import ConfigError, load_config

    tree = tomllib.loads((ROOT / "configs" / "real_robot.example.toml").read_text())
    tree["urdf"] = str(ROOT / "urdf" / "mobile_manipulator.urdf")
    run = _file_parser(tmp_path, "robot.toml", load_config)
    run(_toml(tree))
    _check(*fuzz(run, _mixed(tree, _toml, np.random.default_rng(SEED)), (ConfigError,), BUDGET_S))


CAMERA = {"width": 256, "height": 128, "K": [[200.0, 0.0, 128.0], [0.0, 200.0, 64.0], [0.0, 0.0, 1.0]],
          "distortion": [0.01, -0.002, 0.0, 0.0, 0.0],
          "T_base_camera": [[1.0, 0.0, 0.0, 0.2], [0.0, 1.0, 0.0, 0.06], [0.0, 0.0, 1.0, 1.1], [0.0, 0.0, 0.0, 1.0]]}


def test_fuzz_calibration(tmp_path):
    from robot_hal.real_driver import ConfigError, load_calibration

    tree = {"format": 1, "cameras": {"left": CAMERA, "right": CAMERA}, "joint_offsets": {"r_j1": 0.01, "base_yaw": -0.002}}
    run = _file_parser(tmp_path, "cal.toml", load_calibration)
    run(_toml(tree))
    _check(*fuzz(run, _mixed(tree, _toml, np.random.default_rng(SEED)), (ConfigError,), BUDGET_S))


# ------------------------------------------------------------------------------------------ URDF
def test_fuzz_urdf(tmp_path):
    import re

    from robot_hal.urdf_spec import UrdfError, load_robot_spec

    good = (ROOT / "urdf" / "mobile_manipulator.urdf").read_bytes()
    rng = np.random.default_rng(SEED)
    numbers = [m.span(1) for m in re.finditer(rb'="(-?[0-9.][0-9. e+-]*)"', good)]

    def attrs():  # a number attribute replaced by a bad value
        for _ in range(N):
            a, b = numbers[int(rng.integers(len(numbers)))]
            bad = [b"nan", b"inf", b"-1e400", b"abc", b"", b"-1", b"0", b"1e308", b"1 2"][int(rng.integers(9))]
            yield good[:a] + bad + good[b:]

    def mixed():
        for x, y in zip(attrs(), byte_mutations(good, rng, N)):
            yield x
            yield y

    run = _file_parser(tmp_path, "r.urdf", load_robot_spec)
    run(good)
    _check(*fuzz(run, mixed(), (UrdfError,), BUDGET_S))


# ------------------------------------------------------------------------------- dataset episode
def test_fuzz_dataset_episode(tmp_path):
    from dataio.dataset import DatasetError, load_episode

    src = episode(tmp_path / "good.npz")
    good = src.read_bytes()
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    rng = np.random.default_rng(SEED)
    bad_arrays = [np.zeros((4, 13), np.float64) * np.nan, np.zeros((0, 8, 16, 3), np.uint8), np.zeros((4, 2), np.int8),
                  np.array("x"), np.zeros((4, 8, 16, 4), np.uint8), np.ones((4, 13), np.complex64), np.array(5.0)]

    def structured():
        for m in tree_mutations(meta, rng, N, json_null=True):
            a = dict(arrays, meta=np.array(json.dumps(m)))
            if rng.random() < 0.5:
                a[list(arrays)[int(rng.integers(len(arrays)))]] = bad_arrays[int(rng.integers(len(bad_arrays)))]
            p = tmp_path / "tmp.npz"
            np.savez(p, **a)
            yield p.read_bytes()

    def mixed():
        for x, y in zip(structured(), byte_mutations(good, rng, N)):
            yield x
            yield y

    run = _file_parser(tmp_path, "e.npz", load_episode)
    run(good)
    _check(*fuzz(run, mixed(), (DatasetError,), BUDGET_S))


# ------------------------------------------------------------------------------------ checkpoint
def test_fuzz_checkpoint(tmp_path):
    import shutil

    from msarnn.checkpoint import CheckpointError, load_checkpoint

    d = tmp_path / "ckpt"
    shutil.copytree(SHIPPED_CKPT, d)
    meta = json.loads((d / "checkpoint.json").read_text())
    weights = (d / "model.safetensors").read_bytes()
    rng = np.random.default_rng(SEED)

    def inputs():
        for m, w in zip(tree_mutations(meta, rng, N, json_null=True), byte_mutations(weights[:4096], rng, N)):
            yield json.dumps(m).encode(), weights
            yield json.dumps(meta).encode(), (w + weights[4096:]) if rng.random() < 0.5 else w[: len(w) // 2]

    def parse(pair):
        (d / "checkpoint.json").write_bytes(pair[0])
        if (d / "model.safetensors").read_bytes() != pair[1]:
            (d / "model.safetensors").write_bytes(pair[1])
        load_checkpoint(d).build_model()  # the weights must fit the model the description names

    parse((json.dumps(meta).encode(), weights))
    _check(*fuzz(parse, inputs(), (CheckpointError,), 2 * BUDGET_S), min_tried=MIN_TRIED // 2)


# ----------------------------------------------------------------------------------- episode log
def test_fuzz_episode_log(tmp_path):
    from studies.report import ReportError, load_episodes, summarize, to_markdown

    recs = [record(episode=i, stages={"grasp": i % 2 == 0, "lift": i % 3 == 0}) for i in range(4)]
    good = "".join(json.dumps(r) + "\n" for r in recs).encode()
    rng = np.random.default_rng(SEED)

    def inputs():
        for t, b in zip(tree_mutations(recs, rng, N, json_null=True), byte_mutations(good, rng, N)):
            yield "".join(json.dumps(r) + "\n" for r in t).encode() if isinstance(t, list) else b
            yield b

    def parse(path):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a truncated last line is a warning, by design
            rows = summarize(load_episodes(path))
        to_markdown(rows)

    run = _file_parser(tmp_path, "episodes.jsonl", parse)
    run(good)
    _check(*fuzz(run, inputs(), (ReportError,), BUDGET_S))


def test_fuzz_traces(tmp_path):
    from studies.analysis import load_traces
    from studies.report import ReportError

    run_dir = tmp_path / "run"
    trace = run_dir / "traces" / "ep.npz"
    trace.parent.mkdir(parents=True)
    np.savez(trace, h_motor=np.random.default_rng(0).normal(size=(30, 8)), motor=np.zeros((30, 13)))
    good = trace.read_bytes()
    log = "".join(json.dumps(record(episode=i, trace=str(trace), lateral_offset=0.15 * (i - 1))) + "\n" for i in range(3))
    (run_dir / "episodes.jsonl").write_text(log)
    rng = np.random.default_rng(SEED)
    bad = [np.zeros((30,)), np.full((30, 8), np.nan), np.zeros((0, 8)), np.array("x"), np.zeros((30, 8), np.complex64)]

    def inputs():
        for b in byte_mutations(good, rng, N):
            yield b
            p = tmp_path / "t.npz"
            np.savez(p, h_motor=bad[int(rng.integers(len(bad)))])
            yield p.read_bytes()

    def parse(data):
        trace.write_bytes(data)
        load_traces([run_dir], task="take_kettle")

    parse(good)
    _check(*fuzz(parse, inputs(), (ReportError,), BUDGET_S))


# ---------------------------------------------------------------------------- command-line values
def test_fuzz_option_values():
    import argparse

    from msarnn.argtypes import count, names, number

    rng = np.random.default_rng(SEED)
    alphabet = list("0123456789-+.eE_ xnaif,") + ["nan", "inf", "1e400", "0x10", "٣"]
    parsers = [count(1), count(0, 256), number(0.0, 2.0), names]
    inputs = ((parsers[i % 4], "".join(rng.choice(alphabet, int(rng.integers(0, 8))))) for i in range(4000))

    def parse(pair):
        parser, text = pair
        value = parser(text)
        if parser is not names:  # an accepted value is within its bounds
            assert value == value and (0 <= value <= 256 if parser is parsers[1] else value >= 0), (text, value)

    _check(*fuzz(parse, inputs, (argparse.ArgumentTypeError,), BUDGET_S))
