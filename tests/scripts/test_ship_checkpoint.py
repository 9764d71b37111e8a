"""scripts/ship_checkpoint.py: the model card's data line names the collection that made the data."""
import json
from script_module import load_script


def test_collect_command_reproduces_the_non_default_settings(tmp_path):
    (tmp_path / "collect.json").write_text(json.dumps({
        "task": "take_kettle", "seed": 3, "start_distance": 0.6, "horizon": 250, "placements": "taught",
        "tempo": "cruise-set-off", "start_jitter": 0.25, "stop_jitter": 0.06}))
    line = load_script("ship_checkpoint").collect_command("take_kettle", 54, str(tmp_path))
    assert line == ("msarnn collect --task take_kettle --episodes 54 --seed 3 --start-distance 0.6 "
                    "--start-jitter 0.25 --horizon 250 --tempo cruise-set-off --stop-jitter 0.06")


def test_collect_command_without_collect_json_is_the_default_collection(tmp_path):
    assert load_script("ship_checkpoint").collect_command("place_coffee", 54, str(tmp_path)) == \
        "msarnn collect --task place_coffee --episodes 54 --seed 0"


def test_a_damaged_collect_json_stops_with_its_path(tmp_path):
    import pytest
    (tmp_path / "collect.json").write_text('{"seed": 0, "tempo"')
    with pytest.raises(SystemExit, match="collect.json: not a readable collect.json"):
        load_script("ship_checkpoint").collect_command("take_kettle", 54, str(tmp_path))


def test_run_wall_s_sums_a_staged_runs_stages_and_falls_back_to_losses_csv(tmp_path):
    mod = load_script("ship_checkpoint")
    staged = tmp_path / "staged"
    staged.mkdir()
    (staged / "stages.json").write_text(json.dumps({
        "stage1": {"wall_s_this_session": 800.0}, "stage2": {"wall_s_this_session": 200.0, "cache_s": 25.0}}))
    assert mod.run_wall_s(staged) == 1025.0
    plain = tmp_path / "plain"
    plain.mkdir()
    (plain / "losses.csv").write_text("step,split,elapsed_s\n10,train,30.5\n10,val,31.0\n20,train,61.0\n")
    assert mod.run_wall_s(plain) == 61.0


def test_run_wall_s_of_a_truncated_stages_json_is_a_one_line_error_naming_the_run(tmp_path):
    import pytest
    (tmp_path / "stages.json").write_text('{"stage1": {"wall_s_this')
    with pytest.raises(SystemExit, match="stages.json / losses.csv give no wall time"):
        load_script("ship_checkpoint").run_wall_s(tmp_path)
