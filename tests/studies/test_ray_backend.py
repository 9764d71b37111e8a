"""Sweeps on Ray: a tiny sweep as Ray tasks writes the process pool's records, and resumes exactly.

Ray is an optional extra, and in the test extra too (CI runs these); without Ray this module is skipped."""
import os
from pathlib import Path

import pytest

ray = pytest.importorskip("ray", reason="Ray is not installed (optional extra: pip install -e '.[ray]')")

from studies.report import EPISODES_FILE, load_episodes  # noqa: E402
from studies.sweep import run_sweep  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CI_SWEEP = ROOT / "scenarios" / "sweeps" / "ci.toml"
TIMING = ("duration_s", "latency_ms", "latency_ms_mean")  # wall-clock figures: differ run to run


def _records(run_dir):
    recs = [{k: v for k, v in r.items() if k not in TIMING} for r in load_episodes(run_dir)]
    return sorted(recs, key=lambda r: (r["task"], r["condition"], r["policy"], r["episode"]))


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray instance for the module (run_sweep joins it and leaves it running)."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING")
    yield
    ray.shutdown()


def test_ray_sweep_writes_the_pools_records_and_resumes_exactly(local_ray, tmp_path):
    pool = tmp_path / "pool"
    run_sweep(CI_SWEEP, pool, workers=2, episodes=1, quiet=True)
    on_ray = tmp_path / "ray"
    rows = run_sweep(CI_SWEEP, on_ray, episodes=1, quiet=True, backend="ray")
    assert (on_ray / "report.md").exists() and sum(r.n for r in rows) == 2
    assert _records(on_ray) == _records(pool) and len(_records(pool)) == 2
    assert ray.is_initialized()  # an instance the sweep did not start is left running

    cut = tmp_path / "cut"  # a sweep killed after its first record, resumed on Ray
    cut.mkdir()
    first = (pool / EPISODES_FILE).read_text().splitlines()[0]
    (cut / EPISODES_FILE).write_text(first + "\n")
    run_sweep(CI_SWEEP, cut, episodes=1, quiet=True, backend="ray", resume=True)
    lines = (cut / EPISODES_FILE).read_text().splitlines()
    assert len(lines) == 2 and lines[0] == first  # only the missing episode ran
    assert _records(cut) == _records(pool)


def test_backend_arguments_are_checked(tmp_path):
    with pytest.raises(ValueError, match=r"--backend 'dask': allowed \['pool', 'ray'\]"):
        run_sweep(CI_SWEEP, tmp_path / "x", backend="dask", quiet=True)
    with pytest.raises(ValueError, match="--address 'auto' is for --backend ray only"):
        run_sweep(CI_SWEEP, tmp_path / "y", address="auto", quiet=True)
    assert not (tmp_path / "x" / EPISODES_FILE).exists()
