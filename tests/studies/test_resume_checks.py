"""Resumes check what they resume: a sweep killed mid-record continues (the cut line repaired), its
records carry fingerprints that the report shows, and a resume of a changed run is refused."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from studies.provenance import policy_fingerprint
from studies.report import load_episodes, summarize, to_markdown
from studies.sweep import run_sweep

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory):
    """A finished expert sweep: 2 episodes of 5 steps (and its sweep file)."""
    d = tmp_path_factory.mktemp("sweep")
    scn = d / "short.toml"
    scn.write_text(f'extends = "{ROOT / "scenarios/take_kettle/nominal.toml"}"\nname = "nominal"\nepisodes = 2\nhorizon = 5\n')
    sw = d / "tiny.toml"
    sw.write_text(f'name = "tiny"\nscenarios = ["{scn}"]\nepisodes = 2\npolicies = ["expert"]\n')
    run_sweep(sw, d / "done", workers=1, quiet=True)
    return sw, d / "done"


def test_every_record_carries_its_fingerprints_and_the_report_shows_them(tiny_sweep):
    sw, done = tiny_sweep
    recs = load_episodes(done)
    assert len(recs) == 2 and len({json.dumps(r["fingerprints"]["episode"]) for r in recs}) == 2
    assert {r["fingerprints"]["policy"] for r in recs} == {policy_fingerprint("expert")}
    assert json.loads((done / "sweep.json").read_text())["study"]["fingerprint"] == recs[0]["fingerprints"]["study"]
    md = (done / "report.md").read_text()
    assert "## Fingerprints" in md and policy_fingerprint("expert") in md and recs[0]["fingerprints"]["study"] in md
    mixed = recs + [dict(recs[0], episode=2, fingerprints=dict(recs[0]["fingerprints"], policy="sha256:00000000000000ff"))]
    assert "(**2 different**)" in to_markdown(summarize(mixed))


def test_a_sweep_killed_mid_record_resumes_to_the_same_records(tiny_sweep, tmp_path, capsys):
    sw, done = tiny_sweep
    cut = tmp_path / "cut"
    shutil.copytree(done, cut)
    log = cut / "episodes.jsonl"
    lines = log.read_bytes().splitlines(keepends=True)
    log.write_bytes(lines[0] + lines[1][: len(lines[1]) // 2])  # what a kill mid-write leaves
    run_sweep(sw, cut, workers=1, quiet=True, resume=True)
    assert "removed a cut-off last line" in capsys.readouterr().err
    key = lambda r: (r["episode"], r["stages"], r["fingerprints"], r["movement_distance_m"])  # noqa: E731
    assert sorted(map(key, load_episodes(cut)), key=str) == sorted(map(key, load_episodes(done)), key=str)


def test_an_unchanged_resume_runs_nothing_and_a_changed_sweep_file_is_refused(tiny_sweep, tmp_path):
    from dataio.errors import InputError

    sw, done = tiny_sweep
    again = tmp_path / "again"
    shutil.copytree(done, again)
    before = (again / "episodes.jsonl").read_bytes()
    run_sweep(sw, again, workers=1, quiet=True, resume=True)
    assert (again / "episodes.jsonl").read_bytes() == before
    edited = tmp_path / "tiny.toml"
    edited.write_text(sw.read_text() + "# an edit\n")
    with pytest.raises(InputError, match=r"cannot resume: it holds study .*tiny\.toml .*this run is .*tiny\.toml"):
        run_sweep(edited, again, workers=1, quiet=True, resume=True)
    assert (again / "episodes.jsonl").read_bytes() == before


def test_a_folder_from_before_fingerprints_is_still_refused_for_another_sweep_or_policy(tiny_sweep, tmp_path):
    """Older folders (no fingerprints, sweep.json without `study`): the sweep's name and the records'
    policy names are still compared; the fingerprints are counted as unchecked."""
    from dataio.errors import InputError

    sw, done = tiny_sweep
    old = tmp_path / "old"
    shutil.copytree(done, old)
    recs = [{k: v for k, v in r.items() if k != "fingerprints"} for r in load_episodes(old)]
    (old / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    (old / "sweep.json").write_text(json.dumps({"sweep": "/x/ablations.toml", "name": "ablations"}))
    with pytest.raises(InputError, match="it holds sweep 'ablations' .*this run is 'tiny'"):
        run_sweep(sw, old, workers=1, quiet=True, resume=True)
    (old / "sweep.json").write_text(json.dumps({"sweep": str(sw), "name": "tiny"}))
    (old / "episodes.jsonl").write_text("".join(json.dumps(dict(r, policy="msa")) + "\n" for r in recs))
    with pytest.raises(InputError, match="is of policy 'msa', which this run does not have"):
        run_sweep(sw, old, workers=1, quiet=True, resume=True)
