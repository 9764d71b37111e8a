"""One DAgger round: layouts are seeded, the expert takes over at step k and plans from there, the
aggregate dataset holds the demonstrations plus kept takeovers whose targets start after k, resumes."""
import json

import numpy as np
import pytest

from studies.collect import collect
from studies.dagger import DAGGER_OFFSET, TakeoverPolicy, dagger, dagger_layout
from dataio.dataset import episode_path, list_episodes, load_episode
from dataio.errors import InputError


def test_layouts_are_seeded_and_inside_the_random_start_ranges():
    a = [dagger_layout(i, 1, (10, 60)) for i in range(50)]
    assert a == [dagger_layout(i, 1, (10, 60)) for i in range(50)]
    assert a != [dagger_layout(i, 2, (10, 60)) for i in range(50)]
    lat, plc, k = map(np.array, zip(*a))
    assert (np.abs(lat) <= 0.15).all() and (np.abs(plc) <= 0.05).all() and ((k >= 10) & (k <= 60)).all()
    assert lat.std() > 0.05 and len(set(k)) > 10


class _Recorder:
    def __init__(self, name):
        self.name, self.resets, self.steps = name, 0, []

    def reset(self):
        self.resets += 1

    def step(self, obs):
        self.steps.append(obs)
        return self.name


def test_the_learner_acts_before_k_and_a_freshly_reset_expert_after():
    learner, expert = _Recorder("L"), _Recorder("E")
    p = TakeoverPolicy(learner, expert, 3)
    p.reset()
    acts = [p.step(t) for t in range(6)]
    assert acts == ["L", "L", "L", "E", "E", "E"] and p.acted == ["learner"] * 3 + ["expert"] * 3
    assert learner.steps == [0, 1, 2] and expert.steps == [3, 4, 5]
    assert expert.resets == 1          # reset at the takeover, so its phases plan from the state it finds


@pytest.mark.slow
def test_a_round_aggregates_demos_and_takeovers_and_resumes(tmp_path):
    demos, out = tmp_path / "demos", tmp_path / "agg"
    assert collect("take_kettle", 1, demos, seed=3, quiet=True)["kept"] == 1
    # the expert as the "learner": a cheap, always-succeeding stand-in for a checkpoint
    s = dagger("take_kettle", "expert", demos, 1, out, seed=4, takeover=(5, 8), quiet=True)
    assert s["dagger_kept"] == 1 and s["demonstrations"] == 1, s
    files = [f.name for f in list_episodes(out)]
    assert files == ["episode_000000.npz", episode_path(out, DAGGER_OFFSET).name]
    ep = load_episode(episode_path(out, DAGGER_OFFSET))
    lateral, placement, k = dagger_layout(0, 4, (5, 8))
    assert ep.meta["source"] == "dagger" and ep.meta["takeover_step"] == k and ep.meta["label_from"] == k + 1
    assert ep.meta["lateral_offset"] == lateral and ep.stages[-1].all() and ep.keypoints_px is not None
    log = (out / "dagger_attempts.jsonl").read_text().splitlines()
    again = dagger("take_kettle", "expert", demos, 1, out, seed=4, takeover=(5, 8), quiet=True)
    assert again["dagger_kept"] == 1 and (out / "dagger_attempts.jsonl").read_text().splitlines() == log  # nothing re-run
    with pytest.raises(InputError, match="holds a DAgger round made with"):
        dagger("take_kettle", "expert", demos, 1, out, seed=5, takeover=(5, 8), quiet=True)
    assert json.loads((out / "dagger.json").read_text())["seed"] == 4


@pytest.mark.slow
def test_a_second_round_on_the_first_rounds_aggregate_keeps_its_takeovers(tmp_path):
    """A second round's --demos is the first round's aggregate: it writes episode_2000xx with layouts and
    worlds of its own, and the first round's episode_1000xx stay (they were once overwritten in place)."""
    from studies.dagger import round_offset

    demos, agg1, agg2 = tmp_path / "demos", tmp_path / "agg1", tmp_path / "agg2"
    assert collect("take_kettle", 1, demos, seed=3, quiet=True)["kept"] == 1
    dagger("take_kettle", "expert", demos, 1, agg1, seed=4, takeover=(5, 8), quiet=True)
    first = load_episode(episode_path(agg1, DAGGER_OFFSET))
    assert round_offset(list_episodes(agg1)) == 2 * DAGGER_OFFSET
    s = dagger("take_kettle", "expert", agg1, 1, agg2, seed=4, takeover=(5, 8), quiet=True)
    assert s["dagger_kept"] == 1 and s["demonstrations"] == 2, s
    assert [f.name for f in list_episodes(agg2)] == ["episode_000000.npz", episode_path(agg2, DAGGER_OFFSET).name,
                                                      episode_path(agg2, 2 * DAGGER_OFFSET).name]
    kept = load_episode(episode_path(agg2, DAGGER_OFFSET))
    assert kept.meta == first.meta and np.array_equal(kept.motor, first.motor)  # round 1's takeover untouched
    second = load_episode(episode_path(agg2, 2 * DAGGER_OFFSET))
    assert second.meta["lateral_offset"] != first.meta["lateral_offset"]  # a layout of its own
    assert json.loads((agg2 / "dagger.json").read_text())["first_index"] == 2 * DAGGER_OFFSET
    again = dagger("take_kettle", "expert", agg1, 1, agg2, seed=4, takeover=(5, 8), quiet=True)
    assert again["dagger_kept"] == 1  # resumes: nothing re-run


@pytest.mark.parametrize("kwargs, words", [
    ({"task": "fly"}, "--task 'fly'"),
    ({"episodes": 0}, "--episodes 0"),
    ({"takeover": (0, 5)}, "--takeover 0 5"),
    ({"takeover": (9, 5)}, "--takeover 9 5"),
    ({"demos": "missing"}, "not a folder"),
    ({"policy": "no/such/checkpoint"}, "--policy: checkpoint 'no/such/checkpoint' not found"),
    ({"policy": "checkpoints/place_coffee/msa"}, "trained on task 'place_coffee', but --task is task 'take_kettle'"),
])
def test_bad_arguments_are_refused_before_anything_runs(tmp_path, kwargs, words):
    args = {"task": "take_kettle", "policy": "expert", "demos": tmp_path, "episodes": 1, "out": tmp_path / "o"}
    args.update(kwargs)
    if args["demos"] == "missing":
        args["demos"] = tmp_path / "missing"
    with pytest.raises(InputError, match=__import__("re").escape(words)):
        dagger(**args)
    assert not (tmp_path / "o").exists()


def test_a_truncated_demonstration_is_named_and_nothing_is_written(tmp_path):
    from dataio.dataset import DatasetError

    demos = tmp_path / "demos"
    demos.mkdir()
    (demos / "episode_000000.npz").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(DatasetError, match=r"episode_000000\.npz: unreadable or truncated"):
        dagger("take_kettle", "expert", demos, 1, tmp_path / "o")
    assert not (tmp_path / "o").exists()


def test_a_round_whose_learner_was_replaced_under_the_same_path_is_refused(tmp_path):
    """dagger.json compared the learner's path only: a checkpoint re-trained in place resumed silently."""
    import shutil

    from studies.dagger import DAGGER_SETTINGS

    ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]
    learner = tmp_path / "learner"
    shutil.copytree(ROOT / "checkpoints" / "take_kettle" / "msa", learner)
    demos, out = tmp_path / "demos", tmp_path / "out"
    demos.mkdir()
    out.mkdir()
    settings = {"task": "take_kettle", "policy": str(learner), "demos": str(demos.resolve()), "seed": 1,
                "takeover": [10, 60], "start_distance": 0.5, "horizon": 150,
                "fingerprints": {"policy": "sha256:00000000000000aa", "expert": "expert@0+unknown"}}
    (out / DAGGER_SETTINGS).write_text(json.dumps(settings))
    with pytest.raises(InputError) as e:
        dagger("take_kettle", str(learner), demos, 1, out, quiet=True)
    msg = str(e.value)
    assert "\n" not in msg and "another learner or expert" in msg and "policy: sha256:00000000000000aa then" in msg
    assert sorted(p.name for p in out.iterdir()) == [DAGGER_SETTINGS]  # nothing linked, nothing run


@pytest.mark.slow
def test_takeovers_draw_the_objects_as_wide_as_the_demonstrations(tmp_path):
    """Demonstrations collected with --object-jitter: the round's takeover worlds use the same draw
    (recorded in dagger.json and each takeover's task settings), not the nominal one."""
    demos, out = tmp_path / "demos", tmp_path / "agg"
    assert collect("take_kettle", 1, demos, seed=3, quiet=True, object_jitter=0.06)["kept"] == 1
    s = dagger("take_kettle", "expert", demos, 1, out, seed=4, takeover=(5, 8), quiet=True)
    assert s["dagger_kept"] == 1, s
    assert json.loads((out / "dagger.json").read_text())["object_jitter"] == 0.06
    assert load_episode(episode_path(out, DAGGER_OFFSET)).meta["task_settings"]["position_jitter"] == 0.06


def test_a_damaged_object_jitter_in_the_demonstrations_settings_is_named(tmp_path):
    demos = tmp_path / "demos"
    demos.mkdir()
    (demos / "collect.json").write_text('{"task": "take_kettle", "object_jitter": "wide"}')
    with pytest.raises(InputError, match=r"collect.json: object_jitter 'wide': allowed 0 .. 0.1 m"):
        dagger("take_kettle", "expert", demos, 1, tmp_path / "o")
    assert not (tmp_path / "o").exists()
