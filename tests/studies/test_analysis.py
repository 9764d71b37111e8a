"""PCA of motor-LSTM states: an encoding of the object's offset is found, its absence is not."""
import json

import numpy as np
import pytest

from studies.analysis import load_traces, motor_state_pca, plot_pca, summary_lines


def _write_run(tmp_path, encode: bool, seed=0):
    rng = np.random.default_rng(seed)
    run = tmp_path / ("enc" if encode else "noise")
    (run / "traces").mkdir(parents=True)
    recs = []
    offsets = [-0.15, -0.15, 0.0, 0.0, 0.15, 0.15, -0.075, 0.075]
    for i, off in enumerate(offsets):
        t = np.arange(60)[:, None]
        h = rng.normal(0, 0.05, (60, 16)) + 0.02 * t * np.linspace(-1, 1, 16)  # shared time course
        if encode:
            h[:, 3] += 4.0 * off                                            # the offset, linearly
        path = run / "traces" / f"ep{i}.npz"
        np.savez(path, h_motor=h, lateral_offset=off)
        recs.append({"task": "place_coffee", "condition": "nominal", "policy": "msa", "episode": i,
                     "start_kind": "unseen" if abs(off) == 0.075 else "taught", "lateral_offset": off,
                     "success": True, "trace": str(path)})
    recs.append({**recs[0], "policy": "expert", "episode": 99, "trace": None})  # no trace: skipped
    (run / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    return run


def test_an_offset_encoded_in_the_state_is_recovered_and_generalizes_to_unseen_starts(tmp_path):
    eps = load_traces([_write_run(tmp_path, encode=True)], task="place_coffee")
    assert list(eps) == ["msa"] and len(eps["msa"]) == 8
    r = motor_state_pca(eps["msa"])
    assert r.r2_taught > 0.9 and r.unseen_mae_m < 0.03
    assert all(c.shape == (60, 2) for c in r.coords) and 0 < r.explained.sum() <= 1
    plot_pca({"msa": r}, tmp_path / "pca.png")
    assert (tmp_path / "pca.png").stat().st_size > 1000
    assert "| msa | 6/2 |" in "\n".join(summary_lines({"msa": r}))


def test_a_state_without_the_offset_does_not_encode_it(tmp_path):
    r = motor_state_pca(load_traces([_write_run(tmp_path, encode=False)])["msa"])
    assert r.r2_taught < 0.9 or r.unseen_mae_m > 0.05


def test_a_run_without_episodes_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="no episodes.jsonl"):
        load_traces([tmp_path])
