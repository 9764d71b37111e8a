"""Rerun recordings: a demonstration and a closed-loop MSARNN episode written as .rrd, read back with
Rerun's own reader (rerun.chunk.RrdReader): the entities, how many steps each holds, and values."""
import sys
from pathlib import Path

import numpy as np
import pytest

from dataio.dataset import SCHEMA_VERSION, Episode, write_episode
from msarnn.cli import main

ROOT = Path(__file__).resolve().parents[2]


def _demo(T=7, H=16, W=32, seed=0) -> Episode:
    rng = np.random.default_rng(seed)
    meta = {"schema_version": SCHEMA_VERSION, "package_version": "test", "task": "place_coffee", "seed": seed,
            "stage_names": ["coarse", "precise"], "control_rate_hz": 10.0}
    stages = np.zeros((T, 2), dtype=bool)
    stages[4:, 0] = True
    kp = rng.uniform(0, 1, (T, 2, 3, 2)).astype(np.float32)
    kp[2, 1, 0] = np.nan  # behind the right camera at step 2: not drawn
    return Episode(left=rng.integers(0, 255, (T, H, W, 3), dtype=np.uint8),
                   right=rng.integers(0, 255, (T, H, W, 3), dtype=np.uint8),
                   motor=rng.normal(size=(T, 13)).astype(np.float32),
                   target=rng.normal(size=(T, 13)).astype(np.float32), stages=stages, meta=meta, keypoints_px=kp)


def _read(path) -> dict[str, list]:
    """entity path → its non-static chunks' record batches (Rerun's reader, nothing of ours)."""
    from rerun.chunk import RrdReader

    out: dict[str, list] = {}
    for c in RrdReader(path).stream().to_chunks():
        if not c.is_static:
            out.setdefault(c.entity_path, []).append(c.to_record_batch())
    return out


def _column(batches, name) -> list:
    return [v for b in batches for v in b.column(name).to_pylist()]


def test_without_rerun_the_view_option_says_how_to_install_it(tmp_path, monkeypatch, capsys):
    write_episode(tmp_path / "ep.npz", _demo())
    monkeypatch.setitem(sys.modules, "rerun", None)  # `import rerun` now raises ImportError
    code = main(["view", str(tmp_path / "ep.npz"), "--rerun", str(tmp_path / "ep.rrd")])
    assert code == 2 and "--rerun needs rerun-sdk: pip install -e '.[rerun]'" in capsys.readouterr().err
    assert not (tmp_path / "ep.rrd").exists()


def test_view_rerun_checks_the_suffix(tmp_path, capsys):
    write_episode(tmp_path / "ep.npz", _demo())
    assert main(["view", str(tmp_path / "ep.npz"), "--rerun", str(tmp_path / "ep.mp4")]) == 2
    assert "--rerun" in capsys.readouterr().err and not (tmp_path / "ep.mp4").exists()


def test_a_demonstration_reads_back_with_rerun_s_own_reader(tmp_path):
    pytest.importorskip("rerun", reason="rerun-sdk is not installed (optional extra: pip install -e '.[rerun]')")
    from studies.rerun_log import MOTOR_LABELS

    ep = _demo()
    write_episode(tmp_path / "ep.npz", ep)
    out = tmp_path / "ep.rrd"
    assert main(["view", str(tmp_path / "ep.npz"), "--rerun", str(out)]) == 0
    assert out.stat().st_size > 0 and not list(tmp_path.glob("*.tmp"))
    from rerun.chunk import RrdReader

    reader = RrdReader(out)
    assert [r.recording_id for r in reader.recordings()] == ["ep"] and len(reader.blueprints()) == 1
    got = _read(out)
    for eye in ("left", "right"):
        assert len(_column(got[f"/eyes/{eye}/image"], "step")) == ep.length
        assert len(_column(got[f"/eyes/{eye}/keypoints"], "step")) == ep.length
    assert "/eyes/left/attention" not in got  # a demonstration has no policy, hence no attention points
    assert len(MOTOR_LABELS) == 13 and len(set(MOTOR_LABELS)) == 13
    for dof in MOTOR_LABELS:
        for kind in ("measured", "commanded"):
            assert _column(got[f"/motor/{dof}/{kind}"], "step") == list(range(ep.length))
    # values: lift measured at step 5, the coarse flag, the base path's last point (x, -y)
    lift = _column(got["/motor/lift/measured"], "Scalars:scalars")
    assert lift[5] == pytest.approx([float(ep.motor[5, 12])])
    assert [v[0] for v in _column(got["/stages/coarse"], "Scalars:scalars")] == [0, 0, 0, 0, 1, 1, 1]
    last = _column(got["/base/path"], "LineStrips2D:strips")[-1][0]
    assert len(last) == ep.length and last[-1] == pytest.approx([ep.motor[-1, 9], -ep.motor[-1, 10]], rel=1e-6)
    # keypoints in pixels (col·(W−1), row·(H−1)); the NaN one is left out
    kp = _column(got["/eyes/right/keypoints"], "Points2D:positions")
    assert len(kp[2]) == 2 and len(kp[3]) == 3
    assert kp[3][0] == pytest.approx([ep.keypoints_px[3, 1, 0, 1] * 31, ep.keypoints_px[3, 1, 0, 0] * 15], rel=1e-5)
    assert "/safety/clipped_dof" not in got  # a demonstration records no safety results


def test_eval_rerun_writes_one_recording_per_closed_loop_episode(tmp_path):
    """`msarnn eval --rerun` with the shipped take_kettle MSARNN, 2 episodes of 4 steps: attention points
    P_t and P̂_{t+1} on both eyes, keypoints projected by the twin, safety series, one .rrd per episode,
    named by its record."""
    pytest.importorskip("rerun", reason="rerun-sdk is not installed (optional extra: pip install -e '.[rerun]')")
    from studies.report import load_episodes

    scn = tmp_path / "short.toml"  # the nominal scene, 4 control steps
    scn.write_text(f'extends = "{ROOT / "scenarios" / "take_kettle" / "nominal.toml"}"\nname = "short"\n'
                   'episodes = 2\nhorizon = 4\n')
    out = tmp_path / "run"
    ckpt = str(ROOT / "checkpoints" / "take_kettle" / "msa")
    assert main(["eval", "--policy", ckpt, "--scenario", str(scn), "--rerun", "--out", str(out)]) == 0
    recs = load_episodes(out)
    files = sorted((out / "rerun").glob("*.rrd"))
    assert len(files) == 2 and sorted(r["rerun"] for r in recs) == [str(f) for f in files]
    got = _read(files[0])
    for eye in ("left", "right"):
        pts = _column(got[f"/eyes/{eye}/attention"], "Points2D:positions")
        pred = _column(got[f"/eyes/{eye}/predicted"], "Points2D:positions")
        assert len(pts) == len(pred) == 4 and all(len(p) == 6 for p in pts + pred)  # N = 6 points per eye
        assert all(0 <= x <= 255 and 0 <= y <= 127 for p in pts for x, y in p)
        assert len(_column(got[f"/eyes/{eye}/keypoints"], "step")) == 4
    assert _column(got["/safety/clipped_dof"], "step") == [0, 1, 2, 3]
    assert _column(got["/stages/grasp"], "step") == [0, 1, 2, 3]
