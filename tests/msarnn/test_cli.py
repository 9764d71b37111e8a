"""The `msarnn` command: every subcommand exists and its --help shows an example."""
import pytest

from msarnn.cli import build_parser, main

SUBCOMMANDS = ("info", "demo", "collect", "view", "check-data", "train", "eval", "sweep", "report")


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
