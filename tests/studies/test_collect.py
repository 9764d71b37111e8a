"""Collection: kept episodes validate, a killed collection resumes to the same dataset as an uninterrupted one."""
import os
import signal
import subprocess
import sys
import time

import json

import numpy as np
import pytest

from studies.collect import collect, check_dataset
from dataio.dataset import list_episodes, load_episode, load_self_mask

TASK = "place_coffee"


def _collect_cmd(out, episodes):
    code = f"from studies.collect import collect; collect({TASK!r}, {episodes}, {str(out)!r}, workers=1, seed=5, quiet=True)"
    return [sys.executable, "-c", code]


@pytest.mark.slow
def test_killed_collection_resumes_to_the_same_dataset(tmp_path):
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    summary = collect(TASK, 2, ref, workers=1, seed=5, quiet=True)
    assert summary["kept"] == 2, summary
    assert check_dataset(ref) == []

    proc = subprocess.Popen(_collect_cmd(cut, 2), start_new_session=True)
    deadline = time.monotonic() + 600  # kill after the first episode file: minutes on a loaded machine
    while not list(cut.glob("episode_*.npz")) and time.monotonic() < deadline:
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)  # the whole job, pool workers included, as a kill -9 of the run would
    proc.wait()
    # whatever the kill interrupted, every episode file present is complete and valid
    assert list(cut.glob("episode_*.npz")), "no episode was written within the deadline"
    assert check_dataset(cut) == []

    summary = collect(TASK, 2, cut, workers=1, seed=5, quiet=True)
    assert summary["kept"] == 2
    a, b = list_episodes(ref), list_episodes(cut)
    assert [p.name for p in a] == [p.name for p in b]
    for pa, pb in zip(a, b):
        ea, eb = load_episode(pa), load_episode(pb)
        np.testing.assert_array_equal(ea.motor, eb.motor)
        np.testing.assert_array_equal(ea.left, eb.left)
        assert ea.meta["seed"] == eb.meta["seed"]


def test_collect_rejects_a_folder_of_another_collection(tmp_path):
    (tmp_path / "collect.json").write_text('{"task": "take_kettle", "seed": 0, "start_distance": 0.5, "horizon": 150}')
    with pytest.raises(ValueError, match="holds a collection made with"):
        collect(TASK, 1, tmp_path, seed=0, quiet=True)


def test_collect_rejects_unknown_task(tmp_path):
    with pytest.raises(ValueError, match="allowed"):
        collect("make_tea", 1, tmp_path, quiet=True)


def test_varied_tempo_and_start_jitter_are_seeded_and_recorded(tmp_path):
    """--tempo varied / --start-jitter: each attempt's drive tempo and start distance come from the
    collection seed, are recorded in the episode's metadata, and the robot really starts there and
    waits its pause before setting off."""
    from studies.collect import attempt_variation

    draws = [attempt_variation(a, 5, 0.5, "varied", 0.08) for a in range(40)]
    assert draws == [attempt_variation(a, 5, 0.5, "varied", 0.08) for a in range(40)]
    assert draws != [attempt_variation(a, 6, 0.5, "varied", 0.08) for a in range(40)]
    assert all(0.42 <= d <= 0.58 for d, _ in draws) and len({d for d, _ in draws}) == 40
    assert attempt_variation(0, 5, 0.5, "fixed", 0.0) == (0.5, attempt_variation(0, 5, 0.5, "fixed", 0.08)[1])

    summary = collect("take_kettle", 1, tmp_path, workers=1, seed=5, quiet=True, tempo="varied", start_jitter=0.08)
    assert summary["kept"] == 1, summary
    ep = load_episode(list_episodes(tmp_path)[0])
    distance, tempo = draws[0]
    assert ep.meta["start_distance"] == distance and ep.meta["tempo"] == tempo.to_dict()
    assert ep.motor[0, 9] == pytest.approx(-distance, abs=2e-3)
    moving = np.where(np.abs(np.diff(ep.motor[:, 9])) > 1e-4)[0]
    assert moving[0] >= tempo.pause_before
    assert ep.motor[-1, 9] == pytest.approx(0.0, abs=0.02)    # drove to the working pose: x = 0
    with pytest.raises(ValueError, match="holds a collection made with"):
        collect("take_kettle", 1, tmp_path, workers=1, seed=5, quiet=True)   # the fixed tempo: another collection
    with pytest.raises(ValueError, match=r"--start-jitter 0.4: allowed 0 .. 0.35 m"):
        collect("take_kettle", 1, tmp_path / "x", seed=5, quiet=True, start_jitter=0.4)
    with pytest.raises(ValueError, match=r"reaches 0.95 m: allowed a jittered range below 0.9 m"):
        collect("take_kettle", 1, tmp_path / "x", seed=5, quiet=True, start_distance=0.65, start_jitter=0.3)
    with pytest.raises(ValueError, match=r"--stop-jitter 0.05 with --tempo varied: allowed only with a cruise"):
        collect("take_kettle", 1, tmp_path / "x", seed=5, quiet=True, tempo="varied", stop_jitter=0.05)
    with pytest.raises(ValueError, match=r"--stop-jitter 0.3: allowed 0 .. 0.1 m"):
        collect("take_kettle", 1, tmp_path / "x", seed=5, quiet=True, tempo="cruise", stop_jitter=0.3)
    with pytest.raises(ValueError, match=r"--cruise-speed \(0.1, 0.2\) with --tempo varied: allowed only with a cruise"):
        collect("take_kettle", 1, tmp_path / "x", seed=5, quiet=True, tempo="varied", cruise_speed=(0.1, 0.2))
    with pytest.raises(ValueError, match=r"--cruise-speed: cruise speed range \(0.2, 0.1\): allowed two speeds lo ≤ hi"):
        collect("take_kettle", 1, tmp_path / "x", seed=5, quiet=True, tempo="cruise", cruise_speed=(0.2, 0.1))
    with pytest.raises(ValueError, match=r"--tempo 'slow': allowed \['fixed', 'varied', 'cruise', 'cruise-set-off'\]"):
        collect("take_kettle", 1, tmp_path / "x", seed=5, quiet=True, tempo="slow")


def test_a_cruise_collection_drives_at_the_drawn_speed_for_as_long_as_the_start_needs(tmp_path):
    """--tempo cruise: the base cruises at the attempt's drawn speed (recorded in the metadata), so
    the drive from a far start lasts longer, stops where --stop-jitter drew, and still succeeds."""
    from studies.collect import attempt_variation

    fast = [attempt_variation(a, 2, 0.6, "cruise", 0.25, 0.06, (0.18, 0.24))[1] for a in range(20)]
    assert all(0.18 <= t.cruise_speed <= 0.24 for t in fast)
    draws = [attempt_variation(a, 2, 0.6, "cruise", 0.25, 0.06) for a in range(20)]
    assert all(t.cruise for _, t in draws) and draws == [attempt_variation(a, 2, 0.6, "cruise", 0.25, 0.06) for a in range(20)]
    assert all(abs(t.stop_offset) <= 0.06 for _, t in draws) and len({t.stop_offset for _, t in draws}) == 20
    summary = collect("take_kettle", 1, tmp_path, workers=1, seed=2, quiet=True, tempo="cruise", start_jitter=0.25,
                      start_distance=0.6, horizon=250, stop_jitter=0.06)
    assert summary["kept"] == 1, summary
    ep = load_episode(list_episodes(tmp_path)[0])
    distance, tempo = draws[0]
    assert ep.meta["tempo"] == tempo.to_dict() and ep.meta["tempo"]["cruise_speed"] == tempo.cruise_speed
    v = np.diff(ep.motor[:, 9]) / 0.1
    assert v.max() == pytest.approx(tempo.cruise_speed, rel=0.1)
    moving = np.where(v > 0.01)[0]
    assert moving[-1] - moving[0] >= distance / tempo.cruise_speed * 10 - 5   # steps: as long as the distance needs
    assert ep.motor[-1, 9] == pytest.approx(tempo.stop_offset, abs=0.01)   # stopped off the mark, as drawn
    assert json.loads((tmp_path / "collect.json").read_text())["stop_jitter"] == 0.06
    assert "cruise_speed" not in json.loads((tmp_path / "collect.json").read_text())   # the default range: no key
    with pytest.raises(ValueError, match="holds a collection made with"):   # another speed range is another collection
        collect("take_kettle", 1, tmp_path, workers=1, seed=2, quiet=True, tempo="cruise", start_jitter=0.25,
                start_distance=0.6, horizon=250, stop_jitter=0.06, cruise_speed=(0.18, 0.24))
    again = collect("take_kettle", 1, tmp_path, workers=1, seed=2, quiet=True, tempo="cruise", start_jitter=0.25,
                    start_distance=0.6, horizon=250, stop_jitter=0.06, cruise_speed=(0.08, 0.16))   # the default, named
    assert again["kept"] == 1
    mask = load_self_mask(tmp_path, ep.left.shape[1:3])                     # where it sees its own arm at the start
    assert mask is not None and 0.01 < mask.mean() < 0.2
    dark = ep.left[0][mask[0]].mean(), ep.left[0][~mask[0]].mean()           # the arm is the dark thing in the frame
    assert dark[0] < dark[1] - 30


def test_horizon_is_a_collection_setting(tmp_path):
    """--horizon: every attempt's episode runs that many steps (longer drives need more), it is one of
    the collection's settings (a resume with another is refused) and bad values name the allowed range."""
    from studies.collect import _attempt_maker

    make = _attempt_maker("take_kettle", tmp_path, 3, 0.6, "taught", "varied", 0.25, horizon=250)
    assert all(make(a).spec.horizon == 250 for a in range(3))
    assert _attempt_maker("take_kettle", tmp_path, 3, 0.5, "taught")(0).spec.horizon == 150
    for bad in (0, 2.5, True, 5000):
        with pytest.raises(ValueError, match=r"--horizon .*: allowed an integer 1 .. 2000"):
            collect("take_kettle", 1, tmp_path / "x", seed=5, quiet=True, horizon=bad)
    assert not (tmp_path / "x").exists()


def test_object_jitter_widens_each_objects_draw_and_is_recorded(tmp_path):
    """--object-jitter: the attempts' task objects are drawn over ± that half-width (the settings and
    each episode's task settings say so); the default is the scenario files' nominal; out of range is
    refused with the allowed range."""
    from studies.collect import attempt_spec, _attempt_maker
    from sim.tasks.base import TaskConfig

    assert attempt_spec(TASK, 0, 1, 0.5, 0.0, 0.0).position_jitter == TaskConfig().position_jitter
    assert attempt_spec(TASK, 0, 1, 0.5, 0.0, 0.0, object_jitter=0.06).position_jitter == 0.06
    wide = _attempt_maker(TASK, tmp_path, 3, 0.5, "taught", object_jitter=0.06)
    assert all(wide(a).spec.position_jitter == 0.06 for a in range(5))
    assert [wide(a).spec.seed for a in range(5)] == [_attempt_maker(TASK, tmp_path, 3, 0.5, "taught")(a).spec.seed
                                                     for a in range(5)]  # the same worlds, only the draw's width differs
    summary = collect(TASK, 1, tmp_path / "d", workers=1, seed=3, quiet=True, object_jitter=0.06)
    assert summary["kept"] == 1, summary
    assert json.loads((tmp_path / "d" / "collect.json").read_text())["object_jitter"] == 0.06
    assert load_episode(list_episodes(tmp_path / "d")[0]).meta["task_settings"]["position_jitter"] == 0.06
    with pytest.raises(ValueError, match="holds a collection made with"):
        collect(TASK, 1, tmp_path / "d", workers=1, seed=3, quiet=True)   # the nominal jitter: another collection
    with pytest.raises(ValueError, match=r"--object-jitter 0.2: allowed 0 .. 0.1 m"):
        collect(TASK, 1, tmp_path / "x", seed=3, quiet=True, object_jitter=0.2)


def test_anchor_keypoints_are_recorded_after_the_task_keypoints_and_refused_for_a_task_without_them(tmp_path):
    """--anchor-keypoints: the recorder projects the task's keypoints, then its anchor keypoints (2, K + A, 2);
    without the flag only the keypoints, as every collection before it; a task with no anchors is refused
    before anything runs."""
    from types import SimpleNamespace

    from studies.rollout import KeypointRecorder

    task = SimpleNamespace(keypoints=lambda: np.array([[1.0, 0, 0]]), anchor_keypoints=lambda: np.array([[2.0, 0, 0]]))
    robot = SimpleNamespace(project=lambda pts: np.stack([pts[:, :2], pts[:, :2] + 0.5]))   # (2, K, 2)
    world = SimpleNamespace(task=task, robot=robot)
    policy = SimpleNamespace(step=lambda obs: "acted", reset=lambda: None)
    rows, plain = [], []
    assert KeypointRecorder(policy, world, rows, anchors=True).step(None) == "acted"
    KeypointRecorder(policy, world, plain).step(None)
    assert rows[0].shape == (2, 2, 2) and rows[0][0, 1, 0] == 2.0 and rows[0][0, 0, 0] == 1.0
    assert plain[0].shape == (2, 1, 2)
    with pytest.raises(ValueError, match=r"--anchor-keypoints with --task take_kettle: allowed only for a task with "
                                         r"anchor keypoints \(\['retrieve_clothing'\]\)"):
        collect("take_kettle", 1, tmp_path / "x", seed=5, quiet=True, anchor_keypoints=True)
    assert not (tmp_path / "x").exists()
