"""Every kind of bad input on the command line: exit status 2, one line on stderr naming the file or
option, the field and what is allowed, no traceback; nothing run, nothing deleted.

Each case is one row of docs/bad-input.md (test_the_docs_table_lists_every_case keeps them in step).
A case builds its files in tmp_path, runs `msarnn ARGV` in this process, checks the message and then
what must still hold (the files it must not have touched or written).

Length (~640 lines, over the ~450 the project aims at): most of it is the CASES table, one entry per
row of docs/bad-input.md; it stays one table so that the docs test compares both in one place.
"""
from __future__ import annotations

import json
import os
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from badinput import (DELETE, NOMINAL, ROOT, SHIPPED_CKPT, check_cli_case, checkpoint, edit_json, episode, episode_log,
                      record, run_cli, scenario, truncate)

DOC = ROOT / "docs" / "bad-input.md"


@dataclass
class Case:
    id: str
    doc: str                                  # the bad input, as docs/bad-input.md states it
    argv: Callable[[Path], list]              # builds the files in tmp, returns the arguments
    expect: tuple[str, ...]                   # fragments of the one-line message
    after: Callable[[Path], None] | None = field(default=None)  # what must still hold afterwards


def _no_run(t: Path, name: str = "out") -> None:
    assert not (t / name / "episodes.jsonl").exists(), "an episode ran despite the bad input"


def _eval(t: Path, policy, scn=NOMINAL, *extra) -> list:
    return ["eval", "--policy", policy, "--scenario", scn, "--episodes", "1", "--out", t / "out", *extra]


def _sweep_file(t: Path, policies: str, scenarios: str = '["' + str(NOMINAL) + '"]') -> Path:
    return scenario(t / "sweep.toml", f"name = \"s\"\nscenarios = {scenarios}\nepisodes = 1\npolicies = {policies}\n")


def _absent(t: Path, name: str) -> None:
    assert not (t / name).exists(), f"{name} was created despite the bad input"


def _kept(*names):
    def check(t: Path) -> None:
        for n in names:
            assert (t / n).exists(), f"{n} was deleted"
    return check


def _same_bytes(name: str, data: bytes):
    def check(t: Path) -> None:
        assert (t / name).read_bytes() == data, f"{name} was overwritten"
    return check


def _collect_dir(t: Path, task="take_kettle", files=0) -> Path:
    d = t / "data"
    d.mkdir()
    (d / "collect.json").write_text(json.dumps({"task": task, "seed": 0, "start_distance": 0.5, "horizon": 150,
                                                      "placements": "taught"}))
    for i in range(files):
        episode(d / f"episode_{i:06d}.npz", task=task)
    return d


def _pca_run(t: Path, trace_bytes: bytes | None) -> Path:
    run = t / "run"
    tr = run / "traces" / "ep0.npz"
    tr.parent.mkdir(parents=True)
    if trace_bytes is not None:
        tr.write_bytes(trace_bytes)
    episode_log(run, [record(trace=str(tr))])
    return run


def _trace_bytes(t: Path) -> bytes:
    p = t / "x.npz"
    np.savez(p, h_motor=np.ones((20, 8)))
    return p.read_bytes()


def _bad_urdf(t: Path, text: str) -> Path:
    p = t / "robot.urdf"
    p.write_text(text)
    return p


def _non_utf8(path: Path, good: Path) -> Path:
    """`good`'s text with a Latin-1 byte in a comment (what a Windows editor may save)."""
    path.write_bytes(b"# caf\xe9\n" + good.read_bytes())
    return path


CKPT_MSG = "checkpoint.json: field"
CASES = [
    # ------------------------------------------------------------------------------------ collect
    Case("collect-episodes-negative", "`collect --episodes -3`", lambda t: ["collect", "--task", "take_kettle", "--episodes", "-3", "--out", t / "d"],
         ("argument --episodes", "-3 is not allowed", "integer in 1..100000")),
    Case("collect-episodes-zero", "`collect --episodes 0`", lambda t: ["collect", "--task", "take_kettle", "--episodes", "0", "--out", t / "d"],
         ("argument --episodes", "0 is not allowed")),
    Case("collect-episodes-not-integer", "`collect --episodes 2.5`", lambda t: ["collect", "--task", "take_kettle", "--episodes", "2.5", "--out", t / "d"],
         ("argument --episodes", "'2.5' is not an integer")),
    Case("collect-workers-negative", "`collect --workers -2`", lambda t: ["collect", "--task", "take_kettle", "--workers", "-2", "--out", t / "d"],
         ("argument --workers", "-2 is not allowed", "1..256")),
    Case("collect-workers-zero", "`collect --workers 0` (was silently 1)", lambda t: ["collect", "--task", "take_kettle", "--workers", "0", "--out", t / "d"],
         ("argument --workers", "0 is not allowed")),
    Case("collect-seed-negative", "`collect --seed -1`", lambda t: ["collect", "--task", "take_kettle", "--seed", "-1", "--out", t / "d"],
         ("argument --seed", "-1 is not allowed", ">= 0")),
    Case("collect-start-distance-nan", "`collect --start-distance nan`", lambda t: ["collect", "--task", "take_kettle", "--start-distance", "nan", "--out", t / "d"],
         ("argument --start-distance", "nan is not allowed", "0..2 m")),
    Case("collect-start-distance-range", "`collect --start-distance 5`", lambda t: ["collect", "--task", "take_kettle", "--start-distance", "5", "--out", t / "d"],
         ("argument --start-distance", "5 is not allowed")),
    Case("collect-unknown-task", "`collect --task make_tea`", lambda t: ["collect", "--task", "make_tea", "--out", t / "d"],
         ("argument --task", "invalid choice", "take_kettle")),
    Case("collect-tempo-unknown", "`collect --tempo slow`", lambda t: ["collect", "--task", "take_kettle", "--tempo", "slow", "--out", t / "d"],
         ("argument --tempo", "invalid choice", "'varied'")),
    Case("collect-start-jitter-range", "`collect --start-jitter 0.5` (the 100 cm starts would be training data)",
         lambda t: ["collect", "--task", "take_kettle", "--start-jitter", "0.5", "--out", t / "d"],
         ("argument --start-jitter", "0.5 is not allowed")),
    Case("collect-jittered-range-reaches-100cm", "`collect --start-distance 0.7 --start-jitter 0.3` (starts up to 1.0 m)",
         lambda t: ["collect", "--task", "take_kettle", "--start-distance", "0.7", "--start-jitter", "0.3", "--out", t / "d"],
         ("--start-jitter 0.3 reaches 1.00 m", "below 0.9 m"), lambda t: _absent(t, "d")),
    Case("collect-horizon-zero", "`collect --horizon 0`",
         lambda t: ["collect", "--task", "take_kettle", "--horizon", "0", "--out", t / "d"],
         ("argument --horizon", "0 is not allowed")),
    Case("collect-stop-jitter-without-cruise", "`collect --stop-jitter 0.05` without a cruise tempo",
         lambda t: ["collect", "--task", "take_kettle", "--stop-jitter", "0.05", "--out", t / "d"],
         ("--stop-jitter 0.05 with --tempo fixed", "allowed only with a cruise"), lambda t: _absent(t, "d")),
    Case("collect-cruise-speed-reversed", "`collect --tempo cruise --cruise-speed 0.2 0.1` (lo above hi)",
         lambda t: ["collect", "--task", "take_kettle", "--tempo", "cruise", "--cruise-speed", "0.2", "0.1", "--out", t / "d"],
         ("--cruise-speed: cruise speed range (0.2, 0.1)", "lo ≤ hi in 0.02 .. 0.4 m/s"), lambda t: _absent(t, "d")),
    Case("collect-anchor-keypoints-no-anchors", "`collect --task take_kettle --anchor-keypoints` (a task without anchor keypoints)",
         lambda t: ["collect", "--task", "take_kettle", "--anchor-keypoints", "--out", t / "d"],
         ("--anchor-keypoints with --task take_kettle", "allowed only for a task with anchor keypoints (['retrieve_clothing'])"),
         lambda t: _absent(t, "d")),
    Case("collect-placements-unknown", "`collect --placements Wide` (the modes are lower case)",
         lambda t: ["collect", "--task", "place_coffee", "--placements", "Wide", "--out", t / "d"],
         ("--placements 'Wide'", "'continuous', 'wide'"), lambda t: _absent(t, "d")),
    Case("collect-object-jitter-range", "`collect --object-jitter 0.3` (objects drawn 30 cm from their place)",
         lambda t: ["collect", "--task", "place_coffee", "--object-jitter", "0.3", "--out", t / "d"],
         ("argument --object-jitter", "0.3 is not allowed"), lambda t: _absent(t, "d")),
    Case("collect-tempo-into-fixed-folder", "`collect --tempo varied` into a fixed-tempo collection's folder",
         lambda t: ["collect", "--task", "take_kettle", "--episodes", "1", "--tempo", "varied", "--out", _collect_dir(t, files=1)],
         ("holds a collection made with", "'tempo': 'varied'", "another --out"), _kept("data/episode_000000.npz")),
    Case("collect-other-task-folder", "`collect` into another task's dataset folder",
         lambda t: ["collect", "--task", "place_coffee", "--episodes", "1", "--out", _collect_dir(t, files=1)],
         ("holds a collection made with", "'task': 'take_kettle'", "another --out"), _kept("data/episode_000000.npz")),
    Case("collect-foreign-episodes", "`collect` into a folder of episode files it did not make (no collect.json)",
         lambda t: ["collect", "--task", "take_kettle", "--episodes", "1", "--out", episode(t / "d" / "episode_000000.npz").parent],
         ("no collect.json", "another --out"), _kept("d/episode_000000.npz")),
    Case("collect-settings-not-json", "`collect` into a folder whose collect.json is not JSON",
         lambda t: ["collect", "--task", "take_kettle", "--out", scenario(t / "d" / "collect.json", "{task = 1").parent],
         ("collect.json: not a collection settings file", "another --out")),
    Case("collect-more-than-requested", "`collect --episodes 1` into a folder holding 2 kept episodes (was: deleted one)",
         lambda t: ["collect", "--task", "take_kettle", "--episodes", "1", "--out", _collect_dir(t, files=2)],
         ("already holds 2 kept episodes", "nothing is deleted"), _kept("data/episode_000000.npz", "data/episode_000001.npz")),
    Case("collect-out-is-a-file", "`collect --out FILE`",
         lambda t: ["collect", "--task", "take_kettle", "--out", scenario(t / "f.txt", "notes")],
         ("--out", "f.txt: is a file"), _kept("f.txt")),
    # ------------------------------------------------------------------------------ view / check-data
    Case("view-missing-episode", "`view` of a file that does not exist", lambda t: ["view", t / "nope.npz"],
         ("nope.npz: file not found",)),
    Case("view-truncated-episode", "`view` of a truncated episode file",
         lambda t: ["view", truncate(episode(t / "e.npz")), "--out", t / "e.png"],
         ("e.npz: unreadable or truncated episode file",)),
    Case("view-bad-suffix", "`view --out strip.gif`", lambda t: ["view", episode(t / "e.npz"), "--out", t / "strip.gif"],
         ("--out", "'.gif' is not allowed", ".png", ".mp4")),
    Case("view-every-zero", "`view --every 0`", lambda t: ["view", episode(t / "e.npz"), "--every", "0"],
         ("argument --every", "0 is not allowed")),
    Case("view-rerun-bad-suffix", "`view --rerun ep.mp4`", lambda t: ["view", episode(t / "e.npz"), "--rerun", t / "ep.mp4"],
         ("--rerun", "'.mp4' is not allowed", "allowed: .rrd")),
    Case("view-rerun-exists", "`view --rerun` naming an existing file (no --overwrite)",
         lambda t: ["view", episode(t / "e.npz"), "--rerun", scenario(t / "mine.rrd", "my recording")],
         ("mine.rrd exists", "--overwrite"), _same_bytes("mine.rrd", b"my recording")),
    Case("view-out-exists", "`view --out` naming an existing file (no --overwrite)",
         lambda t: ["view", episode(t / "e.npz"), "--out", scenario(t / "mine.png", "my picture")],
         ("mine.png exists", "--overwrite"), _same_bytes("mine.png", b"my picture")),
    Case("view-wrong-schema", "`view` of an episode file with another schema_version",
         lambda t: ["view", _episode_meta(t, schema_version=7)], ("schema_version 7", "reads schema_version 1")),
    Case("view-stage-names-not-list", "`view` of an episode whose meta stage_names is not a list",
         lambda t: ["view", _episode_meta(t, stage_names=3)], ("meta field 'stage_names'", "non-empty list")),
    Case("view-motor-nan", "`view` of an episode whose motor array holds NaN",
         lambda t: ["view", _episode_array(t, "motor", np.full((4, 13), np.nan, np.float32))], ("'motor' holds non-finite",)),
    Case("view-motor-wrong-shape", "`view` of an episode whose motor array is (T, 12)",
         lambda t: ["view", _episode_array(t, "motor", np.zeros((4, 12), np.float32))], ("'motor' must be (T=4, 13)",)),
    Case("check-data-missing-folder", "`check-data` of a folder that does not exist", lambda t: ["check-data", t / "nope"],
         ("nope: not a folder",)),
    Case("check-data-empty-folder", "`check-data` of a folder without episodes", lambda t: ["check-data", t],
         ("no episode_*.npz files",)),
    # ------------------------------------------------------------------------------------- train
    Case("train-config-not-utf8", "`train --config` of a file that is not UTF-8",
         lambda t: ["train", "--data", t, "--out", t / "run", "--config", _non_utf8(t / "c.toml", ROOT / "configs" / "train_cpu.toml")],
         ("c.toml: not UTF-8 text at line 1", "byte 0xe9")),
    Case("train-config-missing", "`train --config` of a file that does not exist",
         lambda t: ["train", "--data", t, "--out", t / "run", "--config", t / "nope.toml"], ("nope.toml: config file not found",)),
    Case("train-config-invalid-toml", "`train --config` of a file that is not TOML",
         lambda t: ["train", "--data", t, "--out", t / "run", "--config", scenario(t / "c.toml", "[optim\nlr = 1")],
         ("c.toml: not valid TOML",)),
    Case("train-base-repr-unknown", "`train --config` with `[data] base_repr = \"twist\"`",
         lambda t: ["train", "--data", t, "--out", t / "run", "--config", scenario(t / "c.toml", 'recipe = "cpu"\n[data]\nbase_repr = "twist"\n')],
         ("[data] base_repr 'twist' not in ['pose', 'velocity']",), lambda t: _no_run(t, "run")),
    Case("train-stage3-without-stage2", "`train --stage2-steps 0 --stage3-steps 5`",
         lambda t: ["train", "--data", t, "--out", t / "run", "--recipe", "cpu", "--stage2-steps", "0", "--stage3-steps", "5"],
         ("[stage3] steps > 0 needs [stage2] steps ≥ 1",), lambda t: _absent(t, "run")),
    Case("train-point-input-lr-zero", "`train --config` with `[stage2] point_input_lr = 0`",
         lambda t: ["train", "--data", t, "--out", t / "run", "--config", scenario(t / "c.toml", 'recipe = "cpu"\n[stage2]\npoint_input_lr = 0\n')],
         ("[stage2] point_input_lr must be in (0, 100], got 0",), lambda t: _absent(t, "run")),
    Case("train-object-weight-negative", "`train --config` with `[stage2] object_weight = -1`",
         lambda t: ["train", "--data", t, "--out", t / "run", "--config", scenario(t / "c.toml", 'recipe = "cpu"\n[stage2]\nobject_weight = -1\n')],
         ("[stage2] object_weight must be in [0, 100] (0 = no object probe), got -1",), lambda t: _absent(t, "run")),
    Case("train-point-noise-range", "`train --config` with `[stage2] point_noise = 0.5` (half the image)",
         lambda t: ["train", "--data", t, "--out", t / "run", "--config", scenario(t / "c.toml", 'recipe = "cpu"\n[stage2]\npoint_noise = 0.5\n')],
         ("[stage2] point_noise must be in [0, 0.1] (a std in image fractions), got 0.5",), lambda t: _absent(t, "run")),
    Case("train-free-run-range", "`train --config` with `[stage2] free_run = 2` (a share above one)",
         lambda t: ["train", "--data", t, "--out", t / "run", "--config", scenario(t / "c.toml", 'recipe = "cpu"\n[stage2]\nfree_run = 2\n')],
         ("[stage2] free_run must be in [0, 1] (a share of the batch's sequences), got 2",), lambda t: _absent(t, "run")),
    Case("train-target-unknown", "`train --config` with `[data] target = \"action\"` (not a motor target)",
         lambda t: ["train", "--data", t, "--out", t / "run", "--config", scenario(t / "c.toml", 'recipe = "cpu"\n[data]\ntarget = "action"\n')],
         ("[data] target 'action' not in ['state', 'command']",), lambda t: _absent(t, "run")),
    Case("train-target-command-velocity-free-run", "`train --config` with `[data] target = \"command\"`, `base_repr = \"velocity\"` and `[stage2] free_run = 0.5`",
         lambda t: ["train", "--data", t, "--out", t / "run", "--config",
                    scenario(t / "c.toml", 'recipe = "cpu"\n[data]\ntarget = "command"\nbase_repr = "velocity"\n[stage2]\nfree_run = 0.5\n')],
         ("[stage2] free_run > 0 with [data] target = 'command' needs base_repr = 'pose'",), lambda t: _absent(t, "run")),
    Case("train-zoom-focus-one-number", "`train --config` with `[data] zoom_focus = [0.5]` (a row without its column)",
         lambda t: ["train", "--data", t, "--out", t / "run", "--config", scenario(t / "c.toml", 'recipe = "cpu"\n[data]\nzoom_focus = [0.5]\n')],
         ("[data] zoom_focus must be [] (the image centre) or [row, col]",), lambda t: _absent(t, "run")),
    Case("train-config-unknown-key", "`train --config` with an unknown key",
         lambda t: ["train", "--data", t, "--out", t / "run", "--config", scenario(t / "c.toml", "[optim]\nlearning_rate = 1e-3\n")],
         ("[optim]", "unknown key 'learning_rate'", "allowed keys")),
    Case("train-config-wrong-type", "`train --config` with a string where a number belongs",
         lambda t: ["train", "--data", t, "--out", t / "run", "--config", scenario(t / "c.toml", "[optim]\nlr = \"fast\"\n")],
         ("[optim].lr", "expected a number")),
    Case("train-config-nan", "`train --config` with `lr = nan`",
         lambda t: ["train", "--data", t, "--out", t / "run", "--config", scenario(t / "c.toml", "[optim]\nlr = nan\n")],
         ("[optim].lr", "expected a finite number")),
    Case("train-config-inf", "`train --config` with `grad_clip = inf`",
         lambda t: ["train", "--data", t, "--out", t / "run", "--config", scenario(t / "c.toml", "[optim]\ngrad_clip = inf\n")],
         ("[optim].grad_clip", "expected a finite number")),
    Case("train-config-huge-int", "`train --config` with an integer beyond 64 bits",
         lambda t: ["train", "--data", t, "--out", t / "run", "--config", scenario(t / "c.toml", "[run]\nseed = 100000000000000000000000\n")],
         ("[run].seed", "out of range")),
    Case("train-config-bad-variant", "`train --config` with `variant = \"msb\"`",
         lambda t: ["train", "--data", t, "--out", t / "run", "--config", scenario(t / "c.toml", "[model]\nvariant = \"msb\"\n")],
         ("[model] variant 'msb' not in", "'msa'")),
    Case("train-steps-zero", "`train --steps 0`", lambda t: ["train", "--data", t, "--out", t / "run", "--steps", "0", "--recipe", "cpu"],
         ("steps must be ≥ 1",)),
    Case("train-val-fraction", "`train --val-fraction 1.5`",
         lambda t: ["train", "--data", t, "--out", t / "run", "--val-fraction", "1.5", "--recipe", "cpu"], ("val_fraction must be in [0, 1)",)),
    Case("train-threads-negative", "`train --threads -1`",
         lambda t: ["train", "--data", t, "--out", t / "run", "--threads", "-1", "--recipe", "cpu"], ("threads must be ≥ 0",)),
    Case("train-no-episodes", "`train --data` of a folder without episodes",
         lambda t: ["train", "--data", t / "empty", "--out", t / "run", "--recipe", "cpu", "--steps", "1"], ("empty: not a folder",)),
    # ------------------------------------------------------------------------------ eval: options
    Case("eval-episodes-negative", "`eval --episodes -3`", lambda t: _eval(t, "expert")[:-4] + ["--episodes", "-3"],
         ("argument --episodes", "-3 is not allowed")),
    Case("eval-workers-zero", "`eval --workers 0`", lambda t: _eval(t, "expert", NOMINAL, "--workers", "0"),
         ("argument --workers", "0 is not allowed")),
    Case("eval-out-holds-a-run", "`eval --out` of a folder holding an earlier run (no --resume / --overwrite)",
         lambda t: _eval(t, "expert") if episode_log(t / "out", [record()]) else [],
         ("already holds an earlier run (episodes.jsonl)", "--resume", "--overwrite"), _kept("out/episodes.jsonl")),
    Case("eval-out-is-a-file", "`eval --out FILE`",
         lambda t: ["eval", "--policy", "expert", "--scenario", NOMINAL, "--episodes", "1", "--out", scenario(t / "f", "x")],
         ("--out", "is a file")),
    # ---------------------------------------------------------------------------- eval: scenarios
    Case("scenario-not-utf8", "a scenario file that is not UTF-8", lambda t: _eval(t, "expert", _non_utf8(t / "s.toml", NOMINAL)),
         ("s.toml: not UTF-8 text at line 1", "byte 0xe9"), _no_run),
    Case("scenario-missing", "a scenario file that does not exist", lambda t: _eval(t, "expert", t / "nope.toml"),
         ("nope.toml: scenario file not found",)),
    Case("scenario-invalid-toml", "a scenario file that is not TOML", lambda t: _eval(t, "expert", scenario(t / "s.toml", "task = take_kettle")),
         ("s.toml: not valid TOML",)),
    Case("scenario-unknown-key", "a scenario with a misspelt key",
         lambda t: _eval(t, "expert", scenario(t / "s.toml", 'task = "take_kettle"\nepisodes = 1\n[lighting]\nintensty = 0.5\n')),
         ("lighting.intensty: unknown key", "did you mean 'intensity'")),
    Case("scenario-out-of-range", "a scenario value out of range",
         lambda t: _eval(t, "expert", scenario(t / "s.toml", 'task = "take_kettle"\nepisodes = 1\n[start]\ndistance = 3.0\n')),
         ("start.distance: 3.0 is out of range", "0.5..1.5 m")),
    Case("scenario-nan", "a scenario value `nan`",
         lambda t: _eval(t, "expert", scenario(t / "s.toml", 'task = "take_kettle"\nepisodes = 1\n[lighting]\nintensity = nan\n')),
         ("lighting.intensity: nan is out of range",)),
    Case("scenario-unknown-task", "a scenario of an unknown task",
         lambda t: _eval(t, "expert", scenario(t / "s.toml", 'task = "make_tea"\nepisodes = 1\n')), ("task: 'make_tea'", "is not allowed")),
    Case("scenario-extends-cycle", "a scenario that extends itself",
         lambda t: _eval(t, "expert", scenario(t / "s.toml", 'extends = "s.toml"\ntask = "take_kettle"\nepisodes = 1\n')), ("extends: cycle",)),
    # -------------------------------------------------------------------------- eval: checkpoints
    Case("checkpoint-missing", "`--policy` naming no checkpoint (each folder tried listed once)",
         lambda t: _eval(t, t / "nope"), ("checkpoint", "not found (tried", "nope")),
    Case("checkpoint-truncated-weights", "a checkpoint whose model.safetensors is truncated",
         lambda t: _eval(t, _cut_weights(checkpoint(t))), ("model.safetensors: unreadable or truncated weights file",), _no_run),
    Case("checkpoint-no-weights", "a checkpoint folder without model.safetensors",
         lambda t: _eval(t, _drop(checkpoint(t), "model.safetensors")), ("model.safetensors: file not found",), _no_run),
    Case("checkpoint-nan-weights", "a checkpoint whose weights hold NaN",
         lambda t: _eval(t, _nan_weights(checkpoint(t))), ("holds NaN or inf values",), _no_run),
    Case("checkpoint-task-mismatch", "a checkpoint of another task than the scenario's (was a worker traceback)",
         lambda t: _eval(t, ROOT / "checkpoints" / "open_microwave" / "msa"),
         ("trained on task 'open_microwave'", "is task 'take_kettle'"), _no_run),
    Case("checkpoint-bad-task", "checkpoint.json with `task` not a string",
         lambda t: _eval(t, checkpoint(t, task=42)), (CKPT_MSG, "'task'", "non-empty string")),
    Case("checkpoint-bad-variant", "checkpoint.json with an unknown `variant`",
         lambda t: _eval(t, checkpoint(t, variant="msb")), (CKPT_MSG, "'variant'", "'msb' is not allowed", "msa, sa, mono")),
    Case("checkpoint-variant-differs", "checkpoint.json whose `variant` differs from model.variant",
         lambda t: _eval(t, checkpoint(t, variant="sa")), (CKPT_MSG, "'variant'", "differs from model.variant 'msa'")),
    Case("checkpoint-negative-image-size", "checkpoint.json with a negative image size",
         lambda t: _eval(t, _ckpt_model(t, image_height=-32)), ("checkpoint.json: [model] image size -32×64", "at least 4×4")),
    Case("checkpoint-image-size-differs", "checkpoint.json whose `image_size` differs from the model's",
         lambda t: _eval(t, checkpoint(t, image_size=[64, 128])), (CKPT_MSG, "'image_size'", "differs")),
    Case("checkpoint-unknown-field", "checkpoint.json with an unknown top-level field",
         lambda t: _eval(t, checkpoint(t, learning_rate=0.1)), (CKPT_MSG, "'learning_rate'", "unknown field; allowed:")),
    Case("checkpoint-missing-field", "checkpoint.json without a required field",
         lambda t: _eval(t, checkpoint(t, normalization=DELETE)), (CKPT_MSG, "'normalization'", "required field is missing")),
    Case("checkpoint-bad-format", "checkpoint.json of another format version",
         lambda t: _eval(t, checkpoint(t, format=2)), (CKPT_MSG, "'format'", "reads format 1")),
    Case("checkpoint-bad-step", "checkpoint.json with a negative step",
         lambda t: _eval(t, checkpoint(t, step=-5)), (CKPT_MSG, "'step'", "integer >= 0")),
    Case("checkpoint-not-json", "checkpoint.json that is not JSON",
         lambda t: _eval(t, _write(checkpoint(t), "checkpoint.json", b'{"format": 1,')), ("checkpoint.json: not valid JSON",)),
    Case("checkpoint-not-utf8", "checkpoint.json that is not UTF-8",
         lambda t: _eval(t, _write(checkpoint(t), "checkpoint.json", b'{"task": "caf\xe9"}')), ("checkpoint.json: not UTF-8 text",)),
    Case("checkpoint-normalization-nan", "checkpoint.json with NaN in the motor normalization",
         lambda t: _eval(t, _ckpt_norm(t, "std", float("nan"))), (CKPT_MSG, "'normalization.std'", "finite numbers")),
    Case("checkpoint-normalization-size", "checkpoint.json with 12 normalization values for 13 DoF",
         lambda t: _eval(t, _ckpt_norm(t, "mean", None)), (CKPT_MSG, "'normalization.mean'", "has 12 values", "D = 13")),
    Case("checkpoint-model-wrong-type", "checkpoint.json with a model field of the wrong type",
         lambda t: _eval(t, _ckpt_model(t, num_points="six")), ("[model].num_points", "expected an integer")),
    Case("checkpoint-weights-do-not-fit", "weights that do not fit the model the description names",
         lambda t: _eval(t, _ckpt_model(t, point_hidden=32, hidden=None)), ("weights do not fit the model",), _no_run),
    Case("checkpoint-run-folder-empty", "`--policy` naming a folder with neither checkpoint.json nor checkpoints/",
         lambda t: _eval(t, _mkdir(t / "run")), ("neither a checkpoint folder", "checkpoints/step_*")),
    # ------------------------------------------------------------------------------------- sweep
    Case("sweep-workers-negative", "`sweep --workers -2`",
         lambda t: ["sweep", _sweep_file(t, '["expert"]'), "--out", t / "out", "--workers", "-2"], ("argument --workers", "-2 is not allowed")),
    Case("sweep-workers-zero", "`sweep --workers 0` (was silently the CPU count)",
         lambda t: ["sweep", _sweep_file(t, '["expert"]'), "--out", t / "out", "--workers", "0"], ("argument --workers", "0 is not allowed")),
    Case("sweep-episodes-zero", "`sweep --episodes 0`",
         lambda t: ["sweep", _sweep_file(t, '["expert"]'), "--out", t / "out", "--episodes", "0"], ("argument --episodes", "0 is not allowed")),
    Case("sweep-videos-negative", "`sweep --videos -1`",
         lambda t: ["sweep", _sweep_file(t, '["expert"]'), "--out", t / "out", "--videos", "-1"], ("argument --videos", "-1 is not allowed")),
    Case("sweep-policies-empty", "`sweep --policies ,`",
         lambda t: ["sweep", _sweep_file(t, '["expert"]'), "--out", t / "out", "--policies", ","], ("argument --policies", "names nothing")),
    Case("sweep-policies-unknown", "`sweep --policies` naming a policy the sweep lacks",
         lambda t: ["sweep", _sweep_file(t, '["expert"]'), "--out", t / "out", "--policies", "act"], ("no policy named 'act'", "'expert'")),
    Case("sweep-not-utf8", "a sweep file that is not UTF-8",
         lambda t: ["sweep", _non_utf8(t / "sw.toml", ROOT / "scenarios" / "sweeps" / "ci.toml"), "--out", t / "out"], ("sw.toml: not UTF-8 text",)),
    Case("sweep-unknown-key", "a sweep file with an unknown key",
         lambda t: ["sweep", scenario(t / "sw.toml", 'scenarios = ["x"]\npolicies = ["expert"]\nrepeat = 2\n'), "--out", t / "out"],
         ("sw.toml: repeat: unknown key",)),
    Case("sweep-glob-matches-nothing", "a sweep whose scenario glob matches no file",
         lambda t: ["sweep", _sweep_file(t, '["expert"]', '["nowhere/*.toml"]'), "--out", t / "out"], ("scenarios[0]", "matches no file")),
    Case("sweep-policy-missing-task", "a per-task sweep policy without a checkpoint for one of its tasks",
         lambda t: ["sweep", _sweep_file(t, '[{name = "m", place_coffee = "x"}]'), "--out", t / "out"],
         ("policies[0]", "no checkpoint for task(s) take_kettle")),
    Case("sweep-later-policy-task-mismatch", "a sweep whose second policy's checkpoint is of another task (caught before the first episode)",
         lambda t: ["sweep", _sweep_file(t, f'["expert", {{name = "m", path = "{ROOT / "checkpoints/open_microwave/msa"}"}}]'), "--out", t / "out"],
         ("trained on task 'open_microwave'", "policy 'm'"), _no_run),
    Case("sweep-later-policy-missing", "a sweep whose second policy's checkpoint does not exist (caught before the first episode)",
         lambda t: ["sweep", _sweep_file(t, f'["expert", "{t / "nope"}"]'), "--out", t / "out"], ("not found (tried",), _no_run),
    # ------------------------------------------------------------------------------------ report
    Case("report-malformed-middle-line", "`report` of an episodes.jsonl with a malformed middle line",
         lambda t: ["report", episode_log(t / "r", [record(), record(episode=1), record(episode=2)], {1: '{"task": "take'})],
         ("episodes.jsonl:2: not a JSON object",)),
    Case("report-missing-log", "`report` of a folder without episodes.jsonl", lambda t: ["report", t],
         ("episodes.jsonl: no such episode log",)),
    Case("report-not-utf8", "`report` of an episodes.jsonl that is not UTF-8",
         lambda t: ["report", _write(episode_log(t / "r", [record()]), "episodes.jsonl", b'{"task": "caf\xe9"}\n')],
         ("episodes.jsonl:1: not UTF-8 text",)),
    Case("report-nan-field", "`report` of a record with `NaN` movement",
         lambda t: ["report", episode_log(t / "r", [record(movement_distance_m=float("nan"))])], ("'movement_distance_m'", "finite number")),
    Case("report-episode-not-integer", "`report` of a record whose episode index is not an integer",
         lambda t: ["report", episode_log(t / "r", [record(episode=[1])])], ("field 'episode'", "integer >= 0")),
    Case("report-stages-not-bool", "`report` of a record whose stage flags are not true/false",
         lambda t: ["report", episode_log(t / "r", [record(stages={"grasp": 1})])], ("'stages' must be a non-empty object",)),
    Case("report-missing-field", "`report` of a record without `policy`",
         lambda t: ["report", episode_log(t / "r", [{k: v for k, v in record().items() if k != "policy"}])], ("missing field(s) policy",)),
    Case("report-latency-wrong-type", "`report` of a record whose latency is a string",
         lambda t: ["report", episode_log(t / "r", [record(latency_ms="fast")])], ("field 'latency_ms'",)),
    Case("report-empty-log", "`report` of an empty episodes.jsonl", lambda t: ["report", episode_log(t / "r", [])], ("no episodes to report",)),
    Case("report-stage-names-differ", "`report` of records of one row with different stage names",
         lambda t: ["report", episode_log(t / "r", [record(), record(episode=1, stages={"a": True})])], ("differ from",)),
    # --------------------------------------------------------------------------------------- pca
    Case("pca-window-zero", "`pca --window 0`", lambda t: ["pca", t, "--task", "take_kettle", "--out", t / "p.png", "--window", "0"],
         ("argument --window", "0 is not allowed")),
    Case("pca-out-exists", "`pca --out` naming an existing file (no --overwrite)",
         lambda t: ["pca", t, "--task", "take_kettle", "--out", scenario(t / "p.png", "mine")], ("p.png exists", "--overwrite"),
         _same_bytes("p.png", b"mine")),
    Case("pca-bad-suffix", "`pca --out pca.jpg`", lambda t: ["pca", t, "--task", "take_kettle", "--out", t / "p.jpg"], ("'.jpg' is not allowed",)),
    Case("pca-missing-trace", "`pca` of a run whose trace file is gone",
         lambda t: ["pca", _pca_run(t, None), "--task", "take_kettle", "--out", t / "p.png"], ("ep0.npz: trace file not found",)),
    Case("pca-truncated-trace", "`pca` of a run with a truncated trace file",
         lambda t: ["pca", _pca_run(t, _trace_bytes(t)[:200]), "--task", "take_kettle", "--out", t / "p.png"],
         ("ep0.npz: unreadable or truncated trace file",)),
    Case("pca-malformed-log", "`pca` of a run whose episodes.jsonl has a malformed line",
         lambda t: ["pca", episode_log(t / "r", [record(), record(episode=1)], {0: "[1, 2"}), "--task", "take_kettle", "--out", t / "p.png"],
         ("episodes.jsonl:1: not a JSON object",)),
    Case("pca-no-log", "`pca` of a folder without episodes.jsonl",
         lambda t: ["pca", t, "--task", "take_kettle", "--out", t / "p.png"], ("no episodes.jsonl",)),
    # -------------------------------------------------------------------------------------- demo
    Case("demo-out-holds-a-run", "`demo --out` of a folder holding a sweep and notes (was: deleted without a word)",
         lambda t: ["demo", "--out", episode_log(t / "mine", [record()]) if scenario(t / "mine" / "notes.md", "x") else t],
         ("already holds an earlier run", "--overwrite"), _kept("mine/episodes.jsonl", "mine/notes.md")),
    Case("demo-workers-zero", "`demo --workers 0`", lambda t: ["demo", "--out", t / "d", "--workers", "0"], ("argument --workers", "0 is not allowed")),
    Case("demo-sweep-missing", "`demo --sweep` of a file that does not exist",
         lambda t: ["demo", "--out", t / "d", "--sweep", t / "nope.toml"], ("nope.toml: sweep file not found",)),
    # -------------------------------------------------------------------------------------- look
    Case("look-pairs-zero", "`look --pairs 0`", lambda t: ["look", "--policy", SHIPPED_CKPT, "--pairs", "0"], ("argument --pairs", "0 is not allowed")),
    Case("look-workers-negative", "`look --workers -1`", lambda t: ["look", "--policy", SHIPPED_CKPT, "--workers", "-1"],
         ("argument --workers", "-1 is not allowed")),
    Case("look-scenario-task-mismatch", "`look --scenario` of another task than the checkpoint's (caught before the swap episodes)",
         lambda t: ["look", "--policy", SHIPPED_CKPT, "--scenario", ROOT / "scenarios" / "open_microwave" / "nominal.toml"],
         ("scenario task 'open_microwave'", "policy's task is 'take_kettle'")),
    Case("look-out-exists", "`look --out` naming an existing file (no --overwrite)",
         lambda t: ["look", "--policy", SHIPPED_CKPT, "--out", scenario(t / "r.json", "mine")], ("r.json exists", "--overwrite"),
         _same_bytes("r.json", b"mine")),
    # ------------------------------------------------------------------------------- info / URDF
    Case("urdf-missing", "`info --urdf` of a file that does not exist", lambda t: ["info", "--urdf", t / "nope.urdf"],
         ("nope.urdf: cannot read URDF",)),
    Case("urdf-malformed-xml", "a URDF that is not well-formed XML", lambda t: ["info", "--urdf", _bad_urdf(t, "<robot name='r'><link")],
         ("robot.urdf:1:", "malformed XML")),
    Case("urdf-not-a-robot", "a URDF whose root is not <robot>", lambda t: ["info", "--urdf", _bad_urdf(t, "<html/>")],
         ("root element is <html>",)),
    Case("urdf-missing-joint", "a URDF without the joints the motor order needs",
         lambda t: ["info", "--urdf", _bad_urdf(t, "<robot name='r'><link name='a'/></robot>")], ("required joint", "is missing")),
    # ------------------------------------------------------------------------------------ general
    Case("unknown-command", "an unknown subcommand", lambda t: ["colect"], ("invalid choice: 'colect'",)),
    Case("unknown-option", "an unknown option", lambda t: ["report", t, "--fast"], ("unrecognized arguments: --fast",)),
]


# ------------------------------------------------------------------------------- case builders
def _write(d: Path, name: str, data: bytes) -> Path:
    (d / name).write_bytes(data)
    return d


def _mkdir(d: Path) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    return d


def _drop(d: Path, name: str) -> Path:
    (d / name).unlink()
    return d


def _cut_weights(d: Path) -> Path:
    truncate(d / "model.safetensors")
    return d


def _nan_weights(d: Path) -> Path:
    """Overwrite the first value of a float32 tensor with NaN (the header stays valid)."""
    p = d / "model.safetensors"
    data = bytearray(p.read_bytes())
    n = struct.unpack("<Q", data[:8])[0]
    header = json.loads(data[8:8 + n])
    start = next(v["data_offsets"][0] for k, v in header.items() if k != "__metadata__" and v["dtype"] == "F32")
    data[8 + n + start:8 + n + start + 4] = struct.pack("<f", float("nan"))
    p.write_bytes(bytes(data))
    return d


def _ckpt_model(t: Path, **model) -> Path:
    d = checkpoint(t)
    def fn(meta):
        for k, v in model.items():
            if k == "hidden":
                meta.pop("hidden", None)
            else:
                meta["model"][k] = v
    edit_json(d / "checkpoint.json", fn)
    return d


def _ckpt_norm(t: Path, key: str, value) -> Path:
    d = checkpoint(t)
    def fn(meta):
        if value is None:
            meta["normalization"][key] = meta["normalization"][key][:12]
        else:
            meta["normalization"][key][0] = value
    edit_json(d / "checkpoint.json", fn)
    return d


def _episode_meta(t: Path, **changes) -> Path:
    """An episode file whose JSON meta has `changes` (written past the validating writer)."""
    src = episode(t / "good.npz")
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    meta.update(changes)
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(t / "e.npz", **arrays)
    return t / "e.npz"


def _episode_array(t: Path, key: str, value: np.ndarray) -> Path:
    src = episode(t / "good.npz")
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    arrays[key] = value
    np.savez(t / "e.npz", **arrays)
    return t / "e.npz"


# ----------------------------------------------------------------------------------------- tests
@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_cli_bad_input(case: Case, tmp_path, capsys, monkeypatch):
    check_cli_case(case, tmp_path, capsys, monkeypatch)


def test_the_docs_table_lists_every_case():
    """docs/bad-input.md has one row per case, linked to it, and no row without a case."""
    text = DOC.read_text()
    rows = re.findall(r"test_bad_input\.py::test_cli_bad_input\[([\w-]+)\]", text)
    assert sorted(rows) == sorted(c.id for c in CASES)
    assert len({c.id for c in CASES}) == len(CASES)


def test_debug_shows_the_traceback(tmp_path, capsys):
    code, _, err = run_cli(["--debug", "report", tmp_path], capsys)
    assert code == 2 and "Traceback" in err and err.strip().splitlines()[-1].startswith("msarnn report: error:")


def test_not_found_lists_each_folder_once(tmp_path, monkeypatch):
    """The candidates of a relative checkpoint path are listed once each even when cwd is the root."""
    from studies.policies import PROJECT_ROOT, resolve_checkpoint

    monkeypatch.chdir(PROJECT_ROOT)
    with pytest.raises(FileNotFoundError) as e:
        resolve_checkpoint("checkpoints/nope", base=PROJECT_ROOT)
    tried = str(e.value).split("(tried ", 1)[1].rstrip(")").split(", ")
    assert tried == [str(PROJECT_ROOT / "checkpoints" / "nope")]


# ---------------------------------------------------------------------- the other cases
def test_distractors_in_the_target_frame_are_placed_around_the_target(tmp_path):
    """region.frame = "target" (documented, validated) crashed every episode: the world now passes
    the target's position to sim.visual.apply_visuals."""
    from dataclasses import replace

    from studies.scenario import load_scenario
    from sim.tasks import TaskConfig
    from sim.world import World, WorldConfig

    region = '{ x = [0.2, 0.3], y = [0.2, 0.3], frame = "target" }'
    scn = load_scenario(scenario(tmp_path / "s.toml", f'extends = "{NOMINAL}"\nepisodes = 1\n[[distractors]]\ncount = 2\n'
                                 f'region = {region}\nclearance = 0.0\nsize = 0.03\n'))
    spec = scn.episode(0)
    assert [d.frame for d in spec.distractors] == ["target", "target"]
    with World(WorldConfig(task=spec.task, seed=spec.seed, task_config=TaskConfig(**spec.task_config_kwargs()),
                           visual=spec, render=False)) as world:
        tx, ty = world.task.target_xy()
        cx, cy = world.table.center[:2]
        assert len(world.visuals.distractor_positions) == 2
        for x, y, _ in world.visuals.distractor_positions:  # 20-30 cm from the target in x and y, not the table centre
            assert 0.2 - 1e-9 <= (x - cx) - tx <= 0.3 + 1e-9 and 0.2 - 1e-9 <= (y - cy) - ty <= 0.3 + 1e-9
        assert abs(tx) > 0.02  # the target is off the table centre, so the two frames differ


def test_written_files_follow_the_umask(tmp_path):
    """Atomic writes and checkpoint folders got 0600 / 0700 whatever the umask."""
    from dataio.atomic import atomic_write_text

    old = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "a.txt", "x")
        assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o644
        os.umask(0o002)
        atomic_write_text(tmp_path / "b.txt", "x")
        assert (tmp_path / "b.txt").stat().st_mode & 0o777 == 0o664
    finally:
        os.umask(old)


def test_checkpoint_folders_follow_the_umask(tmp_path):
    import torch

    from msarnn.checkpoint import load_checkpoint, save_checkpoint

    ckpt = load_checkpoint(SHIPPED_CKPT)
    old = os.umask(0o022)
    try:
        d = save_checkpoint(tmp_path / "c", ckpt.build_model(), ckpt.normalizer, step=1)
    finally:
        os.umask(old)
    assert d.stat().st_mode & 0o777 == 0o755
    assert all(f.stat().st_mode & 0o777 == 0o644 for f in d.iterdir()), [oct(f.stat().st_mode) for f in d.iterdir()]
    del torch


def test_report_help_shows_a_single_percent_sign(capsys):
    code, out, _ = run_cli(["report", "--help"], capsys)
    assert code == 0 and "99% Wilson" in out and "%%" not in out
    code, out, _ = run_cli(["--help"], capsys)
    assert "99% Wilson" in out and "%%" not in out


def test_the_readme_eval_example_names_a_checkpoint_training_keeps():
    """The README's eval example named step_00001200, which the cpu recipe's pruning deletes."""
    from msarnn.config import cpu_recipe

    cfg = cpu_recipe()
    kept_steps = sorted(set(range(cfg.run.checkpoint_every, cfg.optim.steps + 1, cfg.run.checkpoint_every))
                        | {cfg.optim.steps})[-cfg.run.keep_checkpoints:]
    readme = (ROOT / "README.md").read_text()
    policies = re.findall(r"msarnn eval --policy (\S+)", readme)
    assert policies
    for p in policies:
        m = re.search(r"step_(\d+)", p)
        assert m is None or int(m.group(1)) in kept_steps, f"README names {p}; the recipe keeps only steps {kept_steps}"


def test_a_resumed_collection_does_not_count_a_truncated_episode(tmp_path):
    """_recorded counted every episode_*.npz as kept; a cut file is now set aside (renamed, not
    deleted) and its attempt runs again, and a success logged without its file is run again too."""
    from studies.collect import ATTEMPTS_FILE, _recorded

    episode(tmp_path / "episode_000000.npz")
    truncate(episode(tmp_path / "episode_000001.npz"))
    (tmp_path / ATTEMPTS_FILE).write_text("".join(json.dumps({"attempt": a, "success": True}) + "\n" for a in (0, 1, 2))
                                          + '{"attempt": 3, "succ')
    done, notes = _recorded(tmp_path, "take_kettle")
    assert done == {0: True}
    assert (tmp_path / "episode_000001.npz.bad").exists() and not (tmp_path / "episode_000001.npz").exists()
    assert len(notes) == 1 and "episode_000001.npz.bad" in notes[0] and "attempt 1 runs again" in notes[0]


def test_overwrite_replaces_only_the_run_outputs(tmp_path):
    """--overwrite removes an earlier run's results, never a user's other files."""
    from studies.runfolder import prepare_run_folder

    run = episode_log(tmp_path / "run", [record()])
    (run / "report.md").write_text("r")
    (run / "videos").mkdir()
    (run / "videos" / "a.mp4").write_bytes(b"v")
    (run / "notes.md").write_text("mine")
    (run / "videos" / "keep.txt").write_text("mine too")
    with pytest.raises(FileExistsError, match="--overwrite"):
        prepare_run_folder(run, resume=False, overwrite=False)
    assert prepare_run_folder(run, resume=True, overwrite=False) == []
    removed = prepare_run_folder(run, resume=False, overwrite=True)
    assert sorted(p.name for p in removed) == ["a.mp4", "episodes.jsonl", "report.md"]
    assert sorted(p.name for p in run.rglob("*") if p.is_file()) == ["keep.txt", "notes.md"]


# -------------------------------------------------------- robot config and calibration (no CLI yet)
ROBOT_CASES = {  # id: (doc, which file, TOML text, fragments)
    "robot-config-not-utf8": ("a robot config that is not UTF-8", "config", b"# caf\xe9\ncontrol_rate_hz = 10.0\n", ("not UTF-8",)),
    "robot-config-nan-rate": ("a robot config with `control_rate_hz = nan`", "config", b"control_rate_hz = nan\n",
                              ("control_rate_hz: expected a finite number",)),
    "robot-config-inf-rate": ("a robot config with `servo_rate_hz = inf` (was an OverflowError)", "config", b"servo_rate_hz = inf\n",
                              ("servo_rate_hz: expected a finite number",)),
    "robot-config-unknown-key": ("a robot config with an unknown key", "config", b"rate = 10\n", ("unknown key 'rate'", "allowed keys")),
    "robot-config-ratio": ("a robot config whose servo rate is not a whole multiple of the control rate", "config",
                           b"control_rate_hz = 7.0\n", ("must be a whole number",)),
    "calibration-huge-number": ("a calibration whose K holds a 400-digit integer (was an OverflowError)", "calibration",
                                None, ("cameras.left.K[0][0]", "expected a finite number")),
    "calibration-nan-offset": ("a calibration with a NaN joint offset (was accepted)", "calibration", None,
                               ("joint_offsets.r_j1", "expected a finite number")),
}


def _calibration_text(kind: str) -> bytes:
    from test_fuzz_parsers import CAMERA
    from fuzzing import dump_toml

    left = dict(CAMERA)
    if kind == "calibration-huge-number":
        left["K"] = [[10**400, 0, 1], [0, 1, 1], [0, 0, 1]]
    offsets = {"r_j1": float("nan")} if kind == "calibration-nan-offset" else {}
    return dump_toml({"format": 1, "cameras": {"left": left, "right": CAMERA}, "joint_offsets": offsets}).encode()


@pytest.mark.parametrize("case", sorted(ROBOT_CASES))
def test_robot_file_bad_input(case, tmp_path):
    from robot_hal.real_driver import ConfigError, load_calibration, load_config

    doc, which, text, fragments = ROBOT_CASES[case]
    path = tmp_path / f"{which}.toml"
    path.write_bytes(text if text is not None else _calibration_text(case))
    with pytest.raises(ConfigError) as e:
        (load_config if which == "config" else load_calibration)(path)
    msg = str(e.value)
    assert "\n" not in msg and str(path) in msg
    for f in fragments:
        assert f in msg, (f, msg)
