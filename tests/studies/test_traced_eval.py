"""studies.traced_eval: an evaluation folder's traced episodes beside their scenario file."""
import json
from pathlib import Path

import pytest

from studies.traced_eval import TracedEvalError, traced_episodes

RC = Path(__file__).resolve().parents[2] / "scenarios" / "retrieve_clothing" / "validation.toml"


def _folder(tmp_path, *records):
    (tmp_path / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    return tmp_path


def test_records_come_back_with_the_scenario_covering_every_episode(tmp_path):
    run = _folder(tmp_path, {"task": "retrieve_clothing", "episode": 40, "trace": "t.npz"})
    records, scenario = traced_episodes(run, RC, task="retrieve_clothing")
    assert [r["episode"] for r in records] == [40] and scenario.episodes >= 41
    assert scenario.episode(40).task == "retrieve_clothing"


@pytest.mark.parametrize("records,task,message", [
    ((), None, "no episodes"),
    (({"task": "retrieve_clothing", "episode": 0},), None, "episode 0 has no trace"),
    (({"task": "take_kettle", "episode": 0, "trace": "t.npz"},), None, "another task"),
    (({"task": "retrieve_clothing", "episode": 0, "trace": "t.npz"},), "take_kettle", "this measures take_kettle"),
])
def test_each_problem_names_its_cause(tmp_path, records, task, message):
    with pytest.raises(TracedEvalError, match=message):
        traced_episodes(_folder(tmp_path, *records), RC, task=task)
    with pytest.raises(TracedEvalError, match="no such file"):
        traced_episodes(tmp_path / "none", RC)
