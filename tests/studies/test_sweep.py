"""Sweeps: the CI sweep of the expert over nominal scenarios; a killed sweep resumes to identical results."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from studies.report import load_episodes
from studies.sweep import run_sweep

ROOT = Path(__file__).resolve().parents[2]
CI_SWEEP = ROOT / "scenarios" / "sweeps" / "ci.toml"


def _table(run_dir):
    recs = load_episodes(run_dir)
    return sorted((r["task"], r["condition"], r["policy"], r["episode"], json.dumps(r["stages"]),
                   r["movement_distance_m"], r["seed"]) for r in recs)


@pytest.mark.slow
def test_ci_sweep_expert_nominal_and_resume(tmp_path):
    ref = tmp_path / "ref"
    rows = run_sweep(CI_SWEEP, ref, workers=2, quiet=True)
    assert (ref / "report.md").exists() and (ref / "report.png").exists()
    assert sum(r.n for r in rows) == len(load_episodes(ref)) > 0
    for r in rows:  # the scripted expert solves the nominal scenarios
        assert r.final.k == r.final.n, r

    cut = tmp_path / "cut"
    code = f"from studies.sweep import run_sweep; run_sweep({str(CI_SWEEP)!r}, {str(cut)!r}, workers=1, quiet=True)"
    proc = subprocess.Popen([sys.executable, "-c", code], start_new_session=True)
    log = cut / "episodes.jsonl"
    deadline = time.monotonic() + 120
    while (not log.exists() or not log.read_text().strip()) and time.monotonic() < deadline:
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)  # the whole job, pool workers included, as a kill -9 of the run would
    proc.wait()
    n_before = len(load_episodes(cut))
    assert 0 < n_before < len(load_episodes(ref)), "the kill should land mid-sweep"
    with pytest.raises(FileExistsError, match="--resume"):
        run_sweep(CI_SWEEP, cut, workers=1, quiet=True)
    run_sweep(CI_SWEEP, cut, workers=2, resume=True, quiet=True)
    assert _table(cut) == _table(ref)


def test_select_policies_keeps_the_named_ones_in_file_order_and_names_unknown_ones():
    from studies.scenario import load_sweep
    from studies.sweep import select_policies

    sweep = load_sweep(ROOT / "scenarios" / "sweeps" / "ablations.toml")
    assert [p.name for p in select_policies(sweep, ["mono", "sa"]).policies] == ["sa", "mono"]
    assert select_policies(sweep, None) is sweep
    with pytest.raises(ValueError, match=r"ablations.toml: policies: no policy named 'act'.*'msa', 'sa', 'mono'"):
        select_policies(sweep, ["act"])


def test_sweep_cli_with_an_unknown_policy_fails_with_a_message_and_runs_nothing(tmp_path, capsys):
    from msarnn.cli import main

    code = main(["sweep", str(CI_SWEEP), "--out", str(tmp_path / "o"), "--policies", "nobody"])
    assert code == 2
    assert "no policy named 'nobody'" in capsys.readouterr().err
    assert not (tmp_path / "o" / "episodes.jsonl").exists()
