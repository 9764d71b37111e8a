"""scripts/pinch_height.py: where retrieve_clothing's gripper closes, against the cloth."""
import json

import numpy as np
from script_module import ROOT, load_script, run_script

RC = ROOT / "scenarios" / "retrieve_clothing" / "validation.toml"


def test_the_closing_step_needs_the_gripper_open_first():
    ph = load_script("pinch_height")
    motor = np.zeros((8, 13))
    motor[:, 7] = [0.005, 0.005, 0.03, 0.04, 0.02, 0.012, 0.008, 0.0]   # closed at the start: not a closing
    assert ph.closing_step(motor, 0.015, 0.010) == 6
    motor[:, 7] = 0.04
    assert ph.closing_step(motor, 0.015, 0.010) is None
    motor[:, 7] = 0.005
    assert ph.closing_step(motor, 0.015, 0.010) is None


def test_bad_input_is_one_line(tmp_path):
    r = run_script("pinch_height", "--run", tmp_path, "--scenario", str(RC))
    assert r.returncode != 0 and "episodes.jsonl: no such file" in r.stderr and "Traceback" not in r.stderr
    (tmp_path / "episodes.jsonl").write_text(json.dumps({"task": "take_kettle", "episode": 0}) + "\n")
    r = run_script("pinch_height", "--run", tmp_path, "--scenario", ROOT / "scenarios" / "take_kettle" / "validation.toml")
    assert r.returncode != 0 and "a take_kettle scenario; this measures retrieve_clothing" in r.stderr and "Traceback" not in r.stderr
    r = run_script("pinch_height", "--run", tmp_path, "--scenario", str(RC))
    assert r.returncode != 0 and "another task" in r.stderr and "Traceback" not in r.stderr
    r = run_script("pinch_height", "--run", tmp_path, "--scenario", tmp_path / "none.toml")
    assert r.returncode != 0 and "none.toml" in r.stderr and "Traceback" not in r.stderr


def test_the_experts_pinch_sits_just_above_the_cloth(tmp_path):
    from msarnn.cli import main as cli_main

    out = tmp_path / "eval"
    assert cli_main(["eval", "--policy", "expert", "--scenario", str(RC),
                     "--episodes", "1", "--traces", "--out", str(out)]) in (0, None)
    r = run_script("pinch_height", "--run", out, "--scenario", str(RC), "--json",
                   timeout=300)
    assert r.returncode == 0, r.stderr
    (row,) = json.loads(r.stdout)
    assert row["grasp"] and row["success"] and row["closing_step"] is not None
    assert 0.3 < row["above_grasp_cm"] < 1.6 and row["rise_cm"] < 0.2 and row["beside_grasp_cm"] < 1.0
