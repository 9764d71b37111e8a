"""Object placements independent of the start: task configs, collection layout, scenario knob, keypoints."""
from __future__ import annotations

import numpy as np
import pytest

from studies.collect import attempt_layout
from studies.scenario import ScenarioError, load_scenario
from sim.tasks import TAUGHT_LATERAL, TAUGHT_PLACEMENT, UNSEEN_PLACEMENT, TaskConfig
from sim.world import World, WorldConfig


def test_collection_crosses_three_starts_with_three_placements():
    layout = [attempt_layout(a) for a in range(54)]
    assert sorted(set(layout)) == sorted((s, p) for s in TAUGHT_LATERAL for p in TAUGHT_PLACEMENT)
    assert all(layout.count(x) == 6 for x in set(layout))
    assert {p for _, p in (attempt_layout(a, "fixed") for a in range(9))} == {0.0}
    with pytest.raises(ValueError, match="placements"):
        attempt_layout(0, "random")


def test_continuous_placements_are_seeded_uniform_draws_over_the_taught_range():
    layout = [attempt_layout(a, "continuous", seed=0) for a in range(54)]
    lo, hi = min(TAUGHT_PLACEMENT), max(TAUGHT_PLACEMENT)
    places = np.array([p for _, p in layout])
    assert ((places >= lo) & (places <= hi)).all()
    assert len(set(places.round(6))) == 54  # no two attempts share a placement
    assert {s for s, _ in layout} == set(TAUGHT_LATERAL)  # the starts stay the taught ones
    # independent of the start: every start sees placements on both sides of the nominal place
    for start in TAUGHT_LATERAL:
        mine = [p for s, p in layout if s == start]
        assert min(mine) < -0.01 and max(mine) > 0.01
    assert layout == [attempt_layout(a, "continuous", seed=0) for a in range(54)]  # same seed, same layout
    assert layout != [attempt_layout(a, "continuous", seed=1) for a in range(54)]


def test_wide_layouts_draw_start_and_placement_independently_over_wider_ranges():
    from studies.collect import WIDE_PLACEMENT

    layout = np.array([attempt_layout(a, "wide", seed=0) for a in range(200)])
    starts, places = layout[:, 0], layout[:, 1]
    assert starts.min() >= min(TAUGHT_LATERAL) and starts.max() <= max(TAUGHT_LATERAL)
    assert np.abs(places).max() <= WIDE_PLACEMENT and np.abs(places).max() > max(TAUGHT_PLACEMENT)  # past the taught range
    assert len(set(starts.round(6))) == 200 and len(set(places.round(6))) == 200  # continuous draws
    assert abs(np.corrcoef(starts, places)[0, 1]) < 0.2  # independent: the table does not tell where the object is
    assert (layout == np.array([attempt_layout(a, "wide", seed=0) for a in range(200)])).all()
    assert not (layout == np.array([attempt_layout(a, "wide", seed=1) for a in range(200)])).all()


def test_collect_names_the_allowed_placements(tmp_path):
    from dataio.errors import InputError
    from studies.collect import collect

    with pytest.raises(InputError, match="continuous.*wide"):
        collect("take_kettle", 1, tmp_path / "d", placements="random", quiet=True)


def test_task_config_checks_the_object_offset():
    assert TaskConfig(object_offset=[0, 0.05]).object_offset == (0.0, 0.05)
    with pytest.raises(ValueError, match="object_offset"):
        TaskConfig(object_offset=(0.0, 0.5))


@pytest.mark.parametrize("task", ["place_coffee", "open_microwave", "take_kettle", "retrieve_clothing"])
def test_the_offset_moves_the_objects_and_keypoints_project_into_both_eyes(task):
    kps = []
    for off in (-0.05, 0.05):
        with World(WorldConfig(task=task, seed=3, task_config=TaskConfig(object_offset=(0.0, off)), render=False)) as w:
            w.reset()
            k = w.task.keypoints()
            kps.append(k)
            px = w.robot.project(k)
            assert px.shape == (2, len(k), 2) and np.all((px > 0) & (px < 1))     # in view of both cameras
            assert np.all(px[0, :, 1] > px[1, :, 1])                              # stereo: left col > right col
    shift = kps[1] - kps[0]
    # the cloth settles differently, but the basket (and so the cloth) moved by the offset
    tol = 0.03 if task == "retrieve_clothing" else 1e-6
    assert np.allclose(shift[:, 1], 0.10, atol=tol) and np.allclose(shift[:, 0], 0.0, atol=tol)


def test_a_point_on_the_optical_axis_projects_to_the_image_centre():
    with World(WorldConfig(task="take_kettle", seed=0, render=False)) as w:
        w.reset()
        pos, quat = w.robot.link_pose("cam_left_optical")
        rot = np.array(w.client.getMatrixFromQuaternion(quat)).reshape(3, 3)
        px = w.robot.project((pos + 1.0 * rot[:, 2])[None])
        assert np.allclose(px[0, 0], [0.5, 0.5], atol=1e-6)
        assert np.isnan(w.robot.project((pos - 1.0 * rot[:, 2])[None])).all(axis=-1)[0, 0]   # behind the camera


def _write(tmp_path, body: str):
    p = tmp_path / "s.toml"
    p.write_text('task = "take_kettle"\nepisodes = 18\nseed = 1\n' + body)
    return p


def test_scenario_placement_modes(tmp_path):
    taught = load_scenario(_write(tmp_path, '[start]\nlateral = "taught"\n[target]\nplacement = "taught"\n'))
    grid = {(e.lateral_offset, e.placement) for e in taught.episode_specs()[:9]}
    assert grid == {(s, p) for s in TAUGHT_LATERAL for p in TAUGHT_PLACEMENT}
    mixed = load_scenario(_write(tmp_path, '[target]\nplacement = "taught+unseen"\n'))
    kinds = [e.placement_kind for e in mixed.episode_specs()]
    assert kinds.count("unseen") == 6 and {e.placement for e in mixed.episode_specs() if e.placement_kind == "unseen"} <= set(UNSEEN_PLACEMENT)
    free = load_scenario(_write(tmp_path, '[target]\nplacement = [-0.05, 0.05]\n'))
    vals = [e.placement for e in free.episode_specs()]
    assert all(-0.05 <= v <= 0.05 for v in vals) and len(set(vals)) == len(vals)
    assert load_scenario(_write(tmp_path, "")).episode(0).placement == 0.0
    # placement draws from its own stream: the starts and task seeds are the same with or without it
    plain = load_scenario(_write(tmp_path, ""))
    assert [(e.seed, e.lateral_offset) for e in plain.episode_specs()] == [(e.seed, e.lateral_offset) for e in free.episode_specs()]


@pytest.mark.parametrize("value,part", [('"left"', "allowed"), ("0.5", "0.1"), ("true", "allowed")])
def test_bad_placement_is_a_clear_error(tmp_path, value, part):
    with pytest.raises(ScenarioError, match="target.placement") as e:
        load_scenario(_write(tmp_path, f"[target]\nplacement = {value}\n"))
    assert part in str(e.value)


def test_nominal_scenarios_cover_taught_and_unseen_placements():
    for task in ("place_coffee", "open_microwave", "take_kettle", "retrieve_clothing"):
        kinds = {e.placement_kind for e in load_scenario(f"scenarios/{task}/nominal.toml").episode_specs()}
        assert kinds == {"taught", "unseen"}
