"""scripts/handle_grasp.py: where open_microwave's gripper closes, in the handle bar's frame."""
import json

import numpy as np
from script_module import ROOT, load_script, run_script

OM = ROOT / "scenarios" / "open_microwave" / "validation.toml"


def test_the_closing_step_needs_the_gripper_open_first():
    hg = load_script("handle_grasp")
    motor = np.zeros((7, 13))
    motor[:, 7] = [0.005, 0.005, 0.03, 0.03, 0.02, 0.012, 0.0]   # closed at the start: not a closing
    assert hg.closing_step(motor, 0.022, 0.016) == 5
    motor[:, 7] = 0.03
    assert hg.closing_step(motor, 0.022, 0.016) is None


def test_the_bar_frame_names_depth_lateral_and_along():
    hg = load_script("handle_grasp")
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # the bar's x along world +y
    got = hg.in_bar_frame(np.array([1.0, 2.03, 0.51]), np.array([1.0, 2.0, 0.5]), turn)
    assert np.allclose(got, [0.03, 0.0, 0.01])


def test_bad_input_is_one_line(tmp_path):
    r = run_script("handle_grasp", "--run", tmp_path, "--scenario", str(OM))
    assert r.returncode != 0 and "episodes.jsonl: no such file" in r.stderr and "Traceback" not in r.stderr
    r = run_script("handle_grasp", "--run", tmp_path, "--scenario", str(OM), "--closed", "0.03")
    assert r.returncode != 0 and "--closed" in r.stderr and "Traceback" not in r.stderr
    (tmp_path / "episodes.jsonl").write_text(json.dumps({"task": "take_kettle", "episode": 0}) + "\n")
    r = run_script("handle_grasp", "--run", tmp_path, "--scenario", ROOT / "scenarios" / "take_kettle" / "validation.toml")
    assert r.returncode != 0 and "a take_kettle scenario; this measures open_microwave" in r.stderr
    (tmp_path / "episodes.jsonl").write_text('{"task": "open_microwave", "epis')  # a run killed while writing
    r = run_script("handle_grasp", "--run", tmp_path, "--scenario", str(OM))
    assert r.returncode != 0 and "line 1 is not a JSON record" in r.stderr and "Traceback" not in r.stderr
    (tmp_path / "t.npz").write_bytes(b"PK\x03\x04 truncated")
    (tmp_path / "episodes.jsonl").write_text(json.dumps({"task": "open_microwave", "episode": 0, "success": False,
                                                          "trace": str(tmp_path / "t.npz")}) + "\n")
    r = run_script("handle_grasp", "--run", tmp_path, "--scenario", str(OM))
    assert r.returncode != 0 and "t.npz: not a readable trace" in r.stderr and "Traceback" not in r.stderr


def test_the_expert_closes_just_past_the_bars_axis(tmp_path):
    from msarnn.cli import main as cli_main

    out = tmp_path / "eval"
    assert cli_main(["eval", "--policy", "expert", "--scenario", str(OM),
                     "--episodes", "1", "--traces", "--out", str(out)]) in (0, None)
    r = run_script("handle_grasp", "--run", out, "--scenario", str(OM), "--json", timeout=300)
    assert r.returncode == 0, r.stderr
    (row,) = json.loads(r.stdout)
    assert row["success"] and row["insert"] and row["closing_step"] is not None
    assert 0.2 < row["depth_cm"] < 0.6 and abs(row["lateral_cm"]) < 0.3 and abs(row["along_cm"]) < 0.3
