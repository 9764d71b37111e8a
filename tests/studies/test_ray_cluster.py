"""Sweeps on a Ray cluster of two nodes on 127.0.0.1 (a head and a second node, two raylets):
`msarnn sweep --backend ray --address` spreads its tasks over both, writes the process pool's
records, and a sweep whose second node is killed mid-sweep loses nothing after `--resume`.

The cluster is Ray's own multi-node test harness (ray.cluster_utils.Cluster: each node a raylet of
its own, 1 CPU each, so two tasks at once must run on two nodes); the sweep is the real command in
a subprocess, a driver that joins the cluster by its address as a user's would."""
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray", reason="Ray is not installed (optional extra: pip install -e '.[ray]')")

from studies.report import EPISODES_FILE, load_episodes  # noqa: E402
from studies.sweep import run_sweep  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CI_SWEEP = ROOT / "scenarios" / "sweeps" / "ci.toml"  # expert, two tasks: 2 × EPISODES jobs
EPISODES = 2
TIMING = ("duration_s", "latency_ms", "latency_ms_mean")  # wall-clock figures: differ run to run
TIMEOUT_S = 180  # a sweep of 4 expert episodes takes ~30 s on two busy cores
pytestmark = pytest.mark.slow


def _records(run_dir):
    recs = [{k: v for k, v in r.items() if k not in TIMING} for r in load_episodes(run_dir)]
    return sorted(recs, key=lambda r: (r["task"], r["condition"], r["policy"], r["episode"]))


def _sweep(out: Path, address: str, *extra: str, wait: bool = True):
    cmd = [sys.executable, "-m", "msarnn.cli", "sweep", str(CI_SWEEP), "--out", str(out), "--episodes", str(EPISODES),
           "--backend", "ray", "--address", address, *extra]
    env = dict(os.environ, MSARNN_PROGRESS="0", RAY_USAGE_STATS_ENABLED="0")
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    return proc.communicate(timeout=TIMEOUT_S)[0] if wait else proc


def _nodes_used(output: str) -> int:
    m = re.search(r"ray: (\d+) tasks ran on (\d+) node\(s\)", output)
    assert m, output[-2000:]
    return int(m.group(2))


@pytest.fixture(scope="module")
def pool_records(tmp_path_factory):
    out = tmp_path_factory.mktemp("pool")
    run_sweep(CI_SWEEP, out, workers=2, episodes=EPISODES, quiet=True)
    return _records(out)


@pytest.fixture
def cluster():
    """A head and a second node on this machine, one CPU each; (cluster, the head's loopback address,
    the second node). Ray binds each node to the machine's own IP and maps 127.0.0.1 in an address to
    it, so `--address 127.0.0.1:PORT` reaches the head as a remote node's `HEAD_IP:PORT` would."""
    from ray.cluster_utils import Cluster

    if ray.is_initialized():
        ray.shutdown()
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    second = c.add_node(num_cpus=1)
    c.wait_for_nodes()
    yield c, "127.0.0.1:" + c.address.rsplit(":", 1)[1], second
    c.shutdown()


def test_a_sweep_spreads_over_two_nodes_and_writes_the_pools_records(cluster, pool_records, tmp_path):
    _, address, _ = cluster
    out = _sweep(tmp_path / "ray", address)
    assert _nodes_used(out) == 2, out[-2000:]  # both raylets ran tasks
    assert _records(tmp_path / "ray") == pool_records and len(pool_records) == 2 * EPISODES
    assert (tmp_path / "ray" / "report.md").exists()


def test_killing_the_second_node_mid_sweep_loses_nothing_after_resume(cluster, pool_records, tmp_path):
    c, address, second = cluster
    run = tmp_path / "cut"
    proc = _sweep(run, address, wait=False)
    log = run / EPISODES_FILE
    deadline = time.monotonic() + TIMEOUT_S
    while not (log.exists() and log.read_text().count("\n") >= 1):  # the first record is in
        assert proc.poll() is None and time.monotonic() < deadline, "the sweep ended before its first record"
        time.sleep(0.2)
    recorded_at_kill = log.read_text().count("\n")
    c.remove_node(second, allow_graceful=False)  # its raylet and workers die with the tasks they hold
    assert recorded_at_kill < 2 * EPISODES  # the kill came mid-sweep
    first = proc.communicate(timeout=TIMEOUT_S)[0]  # Ray retries lost tasks on the head, or the sweep stops
    print(f"after the kill: the sweep exited {proc.returncode} with {log.read_text().count(chr(10))} records")
    out = _sweep(run, address, "--resume")
    assert "error" not in out.lower(), out[-2000:]
    # every episode once (a duplicate or a missing one would make the lists differ), as the pool wrote it
    assert _records(run) == pool_records, first[-2000:] + out[-2000:]
