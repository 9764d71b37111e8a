"""Bad input between runs and across the robot link (issue 22): resumes of folders that hold another
run, keys and run folders that must not be replaced, misleading hints. Same contract as
tests/test_bad_input.py (exit status 2, one line naming what differs, nothing run or written), whose
`Case` this file shares; each case is one row of docs/bad-input.md ("Resumes, run folders, keys and
the robot link").
"""
from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from badinput import NOMINAL, ROOT, check_cli_case, checkpoint, edit_json, episode_log, record, scenario
from test_bad_input import DOC, Case, _collect_dir, _mkdir, _pca_run, _same_bytes, _sweep_file, _trace_bytes

BASELINE_CKPT = ROOT / "checkpoints" / "take_kettle" / "act"


def _fps(study: str, policy: str = "sha256:0000000000000001", episode: str = "sha256:0000000000000002") -> dict:
    return {"study": study, "policy": policy, "episode": episode}


def _nominal_fp() -> str:
    from dataio.fingerprint import file_fingerprint

    return file_fingerprint(NOMINAL)


def _kept_log(t: Path) -> None:
    assert len((t / "out" / "episodes.jsonl").read_text().splitlines()) == 1, "a record was appended"


def _other_study(t: Path) -> list:
    out = episode_log(t / "out", [record(policy="expert", fingerprints=_fps("sha256:00000000000000aa"))])
    (out / "sweep.json").write_text(json.dumps({"study": {"path": "scenarios/sweeps/ablations.toml",
                                                          "fingerprint": "sha256:00000000000000aa"}}))
    return ["sweep", _sweep_file(t, '["expert"]'), "--out", out, "--resume"]


def _edited_scenario(t: Path) -> list:
    from dataio.fingerprint import file_fingerprint
    from studies.provenance import policy_fingerprint

    sw = _sweep_file(t, '["expert"]')
    episode_log(t / "out", [record(policy="expert", fingerprints=_fps(file_fingerprint(sw), policy_fingerprint("expert"),
                                                                      "sha256:00000000000000ee"))])
    return ["sweep", sw, "--out", t / "out", "--resume"]


def _reshipped(t: Path) -> list:
    ck = checkpoint(t)
    episode_log(t / "out", [record(policy="ckpt", policy_ref=str(ck), fingerprints=_fps(_nominal_fp(), "sha256:0123456789abcdef"))])
    return ["eval", "--policy", ck, "--scenario", NOMINAL, "--episodes", "1", "--out", t / "out", "--resume"]


def _made_keys(t: Path) -> Path:
    from robot_hal.zmq_keys import make_keys

    keys = make_keys(t / "keys")
    shutil.copy(keys / "server.key_secret", t / "server.key_secret.orig")
    return keys


def _expert_of_another_version(t: Path) -> Path:
    d = _collect_dir(t)
    edit_json(d / "collect.json", lambda s: s.update(fingerprints={"policy": "expert@0.0.1"}))
    return d


def _not_written(name: str):
    def check(t: Path) -> None:
        assert not (t / name).exists(), f"{name} was written"
    return check


CASES = [
    Case("sweep-resume-and-overwrite", "`sweep --resume --overwrite` (was accepted)",
         lambda t: ["sweep", _sweep_file(t, '["expert"]'), "--out", t / "o", "--resume", "--overwrite"],
         ("--resume and --overwrite together", "pass one of them"), _not_written("o/episodes.jsonl")),
    Case("eval-resume-and-overwrite", "`eval --resume --overwrite` (was accepted)",
         lambda t: ["eval", "--policy", "expert", "--scenario", NOMINAL, "--out", t / "o", "--resume", "--overwrite"],
         ("--resume and --overwrite together",), _not_written("o/episodes.jsonl")),
    Case("sweep-resume-other-study", "`sweep A --out FOLDER-OF-B --resume` (was: A's episodes appended to B's, sweep.json replaced)",
         _other_study, ("cannot resume", "holds study scenarios/sweeps/ablations.toml", "use another --out"), _kept_log),
    Case("sweep-resume-edited-scenario", "`sweep --resume` after a scenario file of the sweep was edited",
         _edited_scenario, ("cannot resume", "the scenario episode differs", "sha256:00000000000000ee then"), _kept_log),
    Case("eval-resume-other-policy", "`eval --policy expert --resume` into an eval folder of another policy (was: mixed)",
         lambda t: ["eval", "--policy", "expert", "--scenario", NOMINAL, "--episodes", "1", "--resume",
                    "--out", episode_log(t / "out", [record(fingerprints=_fps(_nominal_fp()))])],
         ("cannot resume", "is of policy 'msa', which this run does not have", "'expert'"), _kept_log),
    Case("eval-resume-reshipped-checkpoint", "`eval --resume` after the checkpoint under the same path was replaced (was: mixed)",
         _reshipped, ("cannot resume", "policy 'ckpt' was sha256:0123456789abcdef then", "the checkpoint changed"), _kept_log),
    Case("eval-robot-example-config", "`eval --robot configs/real_robot.example.toml` (was an AttributeError traceback)",
         lambda t: ["eval", "--robot", ROOT / "configs" / "real_robot.example.toml", "--policy", "expert", "--scenario", NOMINAL,
                    "--episodes", "1", "--out", t / "out"],
         ("refuses to run `eval --robot`", "transport.kind is 'none'", "calibration file not set"), _not_written("out")),
    Case("make-keys-existing", "`make-keys DIR` where DIR holds keys (was: replaced, locking out the robot's clients)",
         lambda t: ["make-keys", _made_keys(t)], ("already holds keys", "server.key_secret", "--overwrite"),
         lambda t: _same_bytes("keys/server.key_secret", (t / "server.key_secret.orig").read_bytes())(t)),
    Case("look-baseline-checkpoint", "`look` of a baseline (ACT) checkpoint (was: numpy warnings, nan and \"looks\")",
         lambda t: ["look", "--policy", BASELINE_CKPT, "--episodes", "0"], ("a baselines checkpoint", "needs an MSARNN checkpoint")),
    Case("pca-misspelt-condition", "`pca --condition` naming no condition of the runs (was: \"run with --traces\")",
         lambda t: ["pca", _pca_run(t, _trace_bytes(t)), "--task", "take_kettle", "--condition", "nominall", "--out", t / "p.png"],
         ("no episodes of condition 'nominall'", "its conditions there: nominal")),
    Case("pca-task-absent", "`pca --task` of a task the runs do not hold (was: \"run with --traces\")",
         lambda t: ["pca", _pca_run(t, _trace_bytes(t)), "--task", "open_microwave", "--out", t / "p.png"],
         ("no episodes of task 'open_microwave'", "the tasks there: take_kettle")),
    Case("view-a-folder", "`view` of a folder (was: \"truncated episode file\")",
         lambda t: ["view", _mkdir(t / "data")], ("data: is a folder", "allowed: an episode file")),
    Case("view-an-mp4", "`view` of an MP4 (was: \"truncated episode file\")",
         lambda t: ["view", scenario(t / "ep.mp4", "\x00\x00\x00\x18ftypmp42"), "--out", t / "s.png"],
         ("ep.mp4: not an episode file", "a .mp4 file"), _not_written("s.png")),
    Case("collect-other-expert", "`collect` resuming a folder collected by another project version's expert",
         lambda t: ["collect", "--task", "take_kettle", "--episodes", "1", "--out", _expert_of_another_version(t)],
         ("whose expert differs", "expert@0.0.1 then"), _not_written("data/attempts.jsonl")),
    Case("report-bad-fingerprints", "`report` of a record whose fingerprints are not an object of strings",
         lambda t: ["report", episode_log(t / "r", [record(fingerprints=5)])], ("field 'fingerprints'", "object of strings")),
]


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_cli_bad_input(case: Case, tmp_path, capsys, monkeypatch):
    check_cli_case(case, tmp_path, capsys, monkeypatch)


def test_the_docs_table_lists_every_case():
    rows = re.findall(r"test_bad_input_runs\.py::test_cli_bad_input\[([\w-]+)\]", DOC.read_text())
    assert sorted(rows) == sorted(c.id for c in CASES) and len({c.id for c in CASES}) == len(CASES)
