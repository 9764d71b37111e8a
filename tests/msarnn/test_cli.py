"""The `msarnn` command: every subcommand exists and its --help shows an example."""
import pytest

from msarnn.cli import build_parser, main

SUBCOMMANDS = ("info", "demo", "collect", "view", "check-data", "train", "eval", "sweep", "report", "serve-twin",
               "make-keys")


def test_top_level_help_lists_every_subcommand(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for name in SUBCOMMANDS:
        assert name in out


@pytest.mark.parametrize("name", SUBCOMMANDS)
def test_subcommand_help_shows_an_example(name, capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args([name, "--help"])
    out = capsys.readouterr().out
    assert "example" in out and f"msarnn {name}" in out


def test_info_reports_13_dof_by_name(capsys):
    assert main(["info"]) == 0
    out = capsys.readouterr().out
    assert "actuated DoF: 13" in out
    for joint in ("r_j1", "r_j7", "r_finger_l", "r_finger_r", "base_x", "base_y", "base_yaw", "torso_lift"):
        assert joint in out


def test_make_keys_writes_both_pairs_and_authorizes_the_client(tmp_path, capsys):
    assert main(["make-keys", str(tmp_path / "k")]) == 0
    for name in ("server.key", "server.key_secret", "client.key", "client.key_secret", "authorized/client.key"):
        assert (tmp_path / "k" / name).is_file()
    assert "server_key" in capsys.readouterr().out


def test_eval_robot_without_a_server_fails_in_one_line(tmp_path, capsys):
    cfg = tmp_path / "robot.toml"
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    cfg.write_text(f'calibration = "{root}/configs/twin_calibration.toml"\nreset_timeout_s = 0.3\n'
                   '[transport]\nkind = "zmq"\naddress = "tcp://127.0.0.1:9"\ntimeout_s = 0.2\n')
    code = main(["eval", "--robot", str(cfg), "--policy", "expert", "--scenario",
                 str(root / "scenarios/take_kettle/nominal.toml"), "--episodes", "1", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("msarnn eval: error: no connection to a robot server")


def test_the_demo_default_folder_moves_on_instead_of_deleting_or_refusing(tmp_path):
    from msarnn.cli import _fresh_demo_folder

    assert _fresh_demo_folder(tmp_path) == tmp_path / "demo"
    (tmp_path / "demo").mkdir()
    (tmp_path / "demo" / "episodes.jsonl").write_text('{"x": 1}\n')
    (tmp_path / "demo" / "notes.md").write_text("mine")
    assert _fresh_demo_folder(tmp_path) == tmp_path / "demo-2"
    assert (tmp_path / "demo" / "notes.md").read_text() == "mine"        # nothing touched
    (tmp_path / "demo-2").mkdir()
    (tmp_path / "demo-2" / "episodes.jsonl").write_text('{"x": 1}\n')
    assert _fresh_demo_folder(tmp_path) == tmp_path / "demo-3"
    assert _fresh_demo_folder(tmp_path, resume=True) == tmp_path / "demo-2"   # --resume: the newest run
