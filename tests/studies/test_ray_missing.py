"""Without Ray installed, `--backend ray` is a one-line error that says how to install it."""
import sys
from pathlib import Path

from msarnn.cli import main

CI_SWEEP = Path(__file__).resolve().parents[2] / "scenarios" / "sweeps" / "ci.toml"


def test_backend_ray_without_ray_says_how_to_install_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    code = main(["sweep", str(CI_SWEEP), "--out", str(tmp_path / "o"), "--backend", "ray", "--episodes", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err == ["msarnn sweep: error: --backend ray needs Ray: pip install -e '.[ray]' "
                                 "(the version is pinned in constraints.txt)"]
    assert not (tmp_path / "o" / "episodes.jsonl").exists()  # nothing ran
