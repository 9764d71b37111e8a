"""studies.demo_check and `msarnn check-data`: does a demonstration set take one way?

The synthetic scenes: an object (a bright square) at a column that the episode's `place` sets; the
arm's joint 3 (motor index 2) goes from 0 to its goal over the episode. One-way data: the goal is a
smooth function of the place. Two-branch data: every place is demonstrated twice, once with the goal
at +1.5 rad and once at −1.5 (mirror branches), so nearly the same scene is shown with two motions.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from dataio.dataset import Episode, episode_path, write_episode
from msarnn.cli import main as cli_main
from studies.demo_check import Demo, check_ways, load_demos, resample, single_linkage

T, H, W = 30, 16, 32


def scene(place: float, rng) -> np.ndarray:
    img = rng.integers(0, 30, size=(T, H, W, 3)).astype(np.uint8)
    c = int(round(4 + place * (W - 12)))
    img[:, 6:10, c:c + 4] = (230, 60, 40)
    return img


def episode(place: float, goal_j3: float, seed: int) -> Episode:
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, T)
    motor = np.zeros((T, 13), np.float32)
    motor[:, 0] = 0.3 * place * s
    motor[:, 2] = goal_j3 * s
    motor[:, 4] = -goal_j3 * s
    motor[:, 9] = 0.5 * s  # the base drives: not an arm joint, never compared
    left = scene(place, rng)
    meta = {"schema_version": 1, "package_version": "test", "task": "synthetic", "seed": seed,
            "stage_names": ["done"], "control_rate_hz": 10.0}
    return Episode(left=left, right=np.roll(left, -2, axis=2), motor=motor, target=motor,
                   stages=np.zeros((T, 1), bool), meta=meta)


def write(folder, episodes) -> None:
    for i, ep in enumerate(episodes):
        write_episode(episode_path(folder, i), ep)


def one_way(n: int = 12) -> list[Episode]:
    places = np.linspace(0.0, 1.0, n)
    return [episode(p, -1.2 + 0.4 * p, seed=i) for i, p in enumerate(places)]


def two_branch(n: int = 12) -> list[Episode]:
    places = np.repeat(np.linspace(0.0, 1.0, n // 2), 2)
    return [episode(p, 1.5 if i % 2 else -1.5, seed=i) for i, p in enumerate(places)]


def demos(eps) -> list[Demo]:
    return [Demo(f"e{i}", ep.motor.astype(np.float64), ep.left[0], ep.right[0]) for i, ep in enumerate(eps)]


def test_single_linkage_chains_continuous_variation_and_splits_branches():
    chain = np.arange(10, dtype=float)[:, None] * 0.5      # neighbours 0.5 apart: one group
    assert len(set(single_linkage(chain, 1.0))) == 1
    two = np.array([[0.0], [0.1], [3.0], [3.2], [3.1]])
    labels = single_linkage(two, 1.0)
    assert labels.tolist() == [1, 1, 0, 0, 0]               # the larger group first


def test_one_way_data_passes():
    report = check_ways(demos(one_way()))
    assert report.ok and report.ways == 1 and report.groups == 1
    assert report.verdict.startswith("one way")
    assert not report.unpredictable


def test_two_branch_data_is_found_and_called_unpredictable():
    report = check_ways(demos(two_branch()))
    assert not report.ok
    assert report.ways == 2 and sorted(report.way_sizes) == [6, 6]
    # every episode's nearest scene is its twin with the mirror motion
    assert len(report.unpredictable) == 12
    assert all(d == pytest.approx(3.0, abs=0.1) for _, _, _, d in report.unpredictable)
    assert report.verdict.startswith("WARNING: 2 ways (6/6 episodes")
    assert "not predictable from the scene" in report.verdict


def test_branches_that_the_scene_tells_apart_are_ways_but_predictable():
    # left half of the places goes one way, right half the other: two ways, each foreseeable from the image
    places = np.linspace(0.0, 1.0, 12)
    eps = [episode(p, -1.5 if p < 0.5 else 1.5, seed=i) for i, p in enumerate(places)]
    report = check_ways(demos(eps))
    assert report.ways == 2 and not report.ok
    assert len(report.unpredictable) <= 2   # only the two episodes at the boundary may have a neighbour across it


def test_bad_input():
    with pytest.raises(ValueError, match="at least 2"):
        check_ways(demos(one_way(2))[:1])
    with pytest.raises(ValueError, match="gap"):
        check_ways(demos(one_way(4)), gap=0.0)
    d = demos(one_way(3))
    d[0] = Demo("odd", d[0].motor[:, :7], d[0].left0, d[0].right0)
    with pytest.raises(ValueError, match="different widths"):
        check_ways(d)


def test_cli_warns_on_two_branch_data_and_writes_json(tmp_path, capsys):
    write(tmp_path / "two", two_branch())
    out = tmp_path / "report.json"
    assert cli_main(["check-data", str(tmp_path / "two"), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "12 episode files, 0 bad" in text
    assert "WARNING: 2 ways" in text and "their arms 3.00 rad apart" in text
    rep = json.loads(out.read_text())
    assert rep["ways"] == 2 and rep["ok"] is False and len(rep["unpredictable"]) == 12
    assert cli_main(["check-data", str(tmp_path / "two"), "--strict"]) == 1


def test_cli_one_way_and_bad_arguments(tmp_path, capsys):
    write(tmp_path / "one", one_way())
    assert cli_main(["check-data", str(tmp_path / "one"), "--strict"]) == 0
    assert "one way: 12 demonstrations" in capsys.readouterr().out
    assert cli_main(["check-data", str(tmp_path / "one"), "--gap", "-1"]) == 2
    assert "--gap -1.0: allowed a number > 0" in capsys.readouterr().err
    assert cli_main(["check-data", str(tmp_path / "missing")]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_lerobot_datasets_are_checked_too(tmp_path, capsys):
    from dataio.lerobot_format import export_lerobot
    from robot_hal.urdf_spec import MOTOR_NAMES

    write(tmp_path / "two", two_branch(6))
    export_lerobot(tmp_path / "two", tmp_path / "lr", MOTOR_NAMES)
    assert len(load_demos(tmp_path / "lr")) == 6
    assert cli_main(["check-data", str(tmp_path / "lr")]) == 0
    assert "WARNING: 2 ways (3/3 episodes" in capsys.readouterr().out


def _late(motor: np.ndarray, hold: int = 15) -> np.ndarray:
    """The same arm move, held at the start for `hold` steps and made in the remaining ones."""
    m = motor.copy()
    s = np.clip((np.arange(T) - hold) / (T - 1 - hold), 0.0, 1.0)
    m[:, [0, 2, 4]] = motor[-1, [0, 2, 4]] * s[:, None]
    return m


def test_one_path_at_different_tempos_is_one_way_and_a_branch_still_is_not():
    """A demonstration that waits, then makes the same arm move late and fast (a longer drive first, as
    `collect --tempo cruise` records), takes the same path: compared along the path, not the clock
    (over time, half of these would be ~1.1 rad from their scene neighbour)."""
    eps = [episode(p, -2.0 - 0.4 * p, seed=i) for i, p in enumerate(np.linspace(0.0, 1.0, 12))]
    d = [Demo(f"e{i}", (_late(ep.motor) if i % 2 else ep.motor).astype(np.float64), ep.left[0], ep.right[0])
         for i, ep in enumerate(eps)]
    over_time = max(np.abs(resample(a.motor[:, :7]) - resample(b.motor[:, :7])).max() for a, b in zip(d[::2], d[1::2]))
    assert over_time > 1.0
    report = check_ways(d)
    assert report.ok and report.ways == 1, report.verdict
    mixed = [Demo(m.name, _late(m.motor) if k % 2 else m.motor, m.left0, m.right0) for k, m in enumerate(demos(two_branch()))]
    assert not check_ways(mixed).ok and check_ways(mixed).ways == 2   # the mirror branch, late: still two ways
