"""Report statistics: Wilson intervals match the paper, episodes.jsonl aggregates into the right k/n."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from studies.report import load_episodes, normal_quantile, overall, summarize, to_markdown, wilson_interval, write_report

# (k, n, lo %, hi %) as printed in the paper's Tables II and III (99% Wilson intervals). Pairs the
# paper prints inconsistently are left out: its Take Kettle column of Table III (0/30 -> 0.0-21.1,
# 1/30 -> 0.4-23.2 beside 0.4-22.1 elsewhere, 29/30 -> 78.7-99.5), 30/30 -> 78.9-100.0,
# 26/30 -> 64.1-96.0, 28/30 -> 72.3-98.9 and the MSARNN column of Retrieve Clothing (5/30, 13/30,
# 15/30, 17/30, 21/30, 24/30) match no single z; 46/50 is printed 97.6 (Table II) and 97.7 (III):
# the exact bound is 97.588.
PAPER_PAIRS = [
    (36, 50, 53.8, 85.0), (49, 50, 85.0, 99.8), (46, 50, 76.6, 97.6), (24, 50, 31.1, 65.3),
    (37, 50, 55.9, 86.5), (3, 50, 1.5, 20.8), (28, 50, 38.3, 72.3), (39, 50, 60.2, 89.3),
    (20, 50, 24.4, 58.0), (38, 50, 58.0, 87.9), (2, 50, 0.8, 18.0), (0, 50, 0.0, 11.7),
    (0, 30, 0.0, 18.1), (8, 30, 11.6, 50.2), (20, 30, 43.4, 83.9), (11, 30, 18.4, 59.7),
    (2, 30, 1.3, 27.7), (6, 30, 7.6, 43.3), (4, 30, 4.1, 35.9), (12, 30, 20.9, 62.7),
    (22, 30, 49.8, 88.4), (23, 30, 53.2, 90.5), (10, 30, 16.1, 56.6), (3, 30, 2.6, 31.9),
    (139, 560, 20.4, 29.8), (222, 560, 34.5, 45.1), (430, 560, 71.9, 81.1),
    (170, 200, 77.4, 90.4),  # Table II's average of the proposed method: 85.0% over 4 × 50
]


@pytest.mark.parametrize("k, n, lo, hi", PAPER_PAIRS)
def test_wilson_matches_the_papers_intervals(k, n, lo, hi):
    a, b = wilson_interval(k, n, 0.99)
    assert (round(100 * a, 1), round(100 * b, 1)) == (lo, hi)


def test_normal_quantile():
    assert normal_quantile(0.995) == pytest.approx(2.5758293035489004, abs=1e-12)
    assert normal_quantile(0.975) == pytest.approx(1.959963984540054, abs=1e-12)
    assert normal_quantile(0.5) == pytest.approx(0.0, abs=1e-12)
    assert normal_quantile(0.1) == pytest.approx(-1.2815515655446004, abs=1e-12)
    with pytest.raises(ValueError):
        normal_quantile(1.0)


def test_wilson_properties():
    rng = np.random.default_rng(0)
    for _ in range(200):
        n = int(rng.integers(1, 300))
        k = int(rng.integers(0, n + 1))
        lo99, hi99 = wilson_interval(k, n, 0.99)
        lo95, hi95 = wilson_interval(k, n, 0.95)
        assert 0.0 <= lo99 <= lo95 <= k / n <= hi95 <= hi99 <= 1.0
        # symmetric in successes and failures
        a, b = wilson_interval(n - k, n, 0.99)
        assert a == pytest.approx(1 - hi99, abs=1e-12) and b == pytest.approx(1 - lo99, abs=1e-12)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0
    for bad in ((3, 2), (-1, 5), (0, 0), (1.5, 3)):
        with pytest.raises(ValueError):
            wilson_interval(*bad)


# ---------------------------------------------------------------------------------------- records
def _records(rng: np.random.Generator) -> list[dict]:
    """Synthetic episodes: known counts per group, the order a sweep would write them in."""
    out = []
    plan = [("place_coffee", "nominal", "msarnn", 50, 45, 36), ("place_coffee", "low_light", "msarnn", 30, 20, 11),
            ("place_coffee", "nominal", "act", 50, 31, 24), ("take_kettle", "nominal", "msarnn", 50, 48, 46)]
    for task, cond, pol, n, k1, k2 in plan:
        stage_names = ("coarse", "precise") if task == "place_coffee" else ("grasp", "lift")
        first = np.zeros(n, bool)
        first[rng.choice(n, k1, replace=False)] = True
        second = np.zeros(n, bool)
        second[rng.choice(np.flatnonzero(first), k2, replace=False)] = True
        for i in range(n):
            out.append({"task": task, "condition": cond, "label": cond.replace("_", " ").title(), "policy": pol,
                        "episode": i, "seed": 1000 + i, "stages": {stage_names[0]: bool(first[i]), stage_names[1]: bool(second[i])},
                        "movement_distance_m": float(0.5 + 0.01 * rng.standard_normal()),
                        "latency_ms": [float(x) for x in 30 + 5 * rng.standard_normal(8)],
                        "refused": 0, "clipped": int(i % 2), "duration_s": 15.0,
                        "start_kind": "unseen" if i % 3 == 2 else "taught"})
    return out


def _write_jsonl(path: Path, records: list[dict], tail: str = "") -> None:
    path.write_text("".join(json.dumps(r) + "\n" for r in records) + tail)


def test_summary_counts_stages_and_statistics(tmp_path):
    recs = _records(np.random.default_rng(1))
    _write_jsonl(tmp_path / "episodes.jsonl", recs)
    rows = summarize(load_episodes(tmp_path))
    assert [(r.task, r.condition, r.policy) for r in rows] == [
        ("place_coffee", "nominal", "msarnn"), ("place_coffee", "low_light", "msarnn"),
        ("place_coffee", "nominal", "act"), ("take_kettle", "nominal", "msarnn")]
    r = rows[0]
    assert [(s.name, s.k, s.n) for s in r.stages] == [("coarse", 45, 50), ("precise", 36, 50)]
    assert (round(100 * r.final.lo, 1), round(100 * r.final.hi, 1)) == (53.8, 85.0)
    assert [s.name for s in rows[3].stages] == ["grasp", "lift"] and rows[3].final.k == 46
    mine = [x for x in recs if (x["condition"], x["policy"], x["task"]) == ("nominal", "msarnn", "place_coffee")]
    move = np.array([x["movement_distance_m"] for x in mine])
    lat = np.concatenate([x["latency_ms"] for x in mine])
    assert r.movement_mean_m == pytest.approx(move.mean()) and r.movement_std_m == pytest.approx(move.std(ddof=1))
    assert r.latency_mean_ms == pytest.approx(lat.mean()) and r.latency_std_ms == pytest.approx(lat.std(ddof=1))
    assert r.clipped == 25 and r.refused == 0 and r.duration_mean_s == 15.0
    unseen_k = sum(x["stages"]["precise"] for x in mine if x["start_kind"] == "unseen")
    assert r.by_start == {"taught": [36 - unseen_k, 34], "unseen": [unseen_k, 16]}
    o = overall(rows, "msarnn")
    assert (o.k, o.n) == (36 + 11 + 46, 130)


def test_latency_stats_pool_exactly():
    base = {"task": "t", "condition": "c", "policy": "p", "stages": {"s": True}}
    xs, ys = [10.0, 12.0, 14.0], [20.0, 30.0]
    recs = [{**base, "episode": 0, "latency_ms": xs},
            {**base, "episode": 1, "latency_ms": {"mean": 25.0, "std": float(np.std(ys, ddof=1)), "n": 2}}]
    (r,) = summarize(recs)
    allx = np.array(xs + ys)
    assert r.latency_mean_ms == pytest.approx(allx.mean()) and r.latency_std_ms == pytest.approx(allx.std(ddof=1))
    (r2,) = summarize([{**base, "episode": i, "latency_ms_mean": v} for i, v in enumerate((30.0, 34.0))])
    assert r2.latency_mean_ms == 32.0 and r2.latency_std_ms == pytest.approx(math.sqrt(8.0))
    (r3,) = summarize([{**base, "episode": 0}])
    assert r3.latency_mean_ms is None and r3.movement_mean_m is None


def test_truncated_last_line_is_ignored_with_a_warning(tmp_path):
    recs = _records(np.random.default_rng(2))[:5]
    _write_jsonl(tmp_path / "episodes.jsonl", recs, tail='{"task": "place_coffee", "condi')
    with pytest.warns(RuntimeWarning, match="truncated last line"):
        got = load_episodes(tmp_path)
    assert got == recs


def test_a_bad_line_in_the_middle_is_an_error_naming_the_line(tmp_path):
    recs = _records(np.random.default_rng(3))[:4]
    p = tmp_path / "episodes.jsonl"
    p.write_text(json.dumps(recs[0]) + "\n{oops\n" + json.dumps(recs[1]) + "\n")
    with pytest.raises(ValueError, match=r"episodes.jsonl:2: not a JSON object"):
        load_episodes(p)
    p.write_text(json.dumps({"task": "t", "policy": "p", "episode": 0, "stages": {"s": True}}) + "\n")
    with pytest.raises(ValueError, match=r":1: missing field\(s\) condition"):
        load_episodes(p)
    p.write_text(json.dumps({"task": "t", "condition": "c", "policy": "p", "episode": 0, "stages": {"s": 1}}) + "\n")
    with pytest.raises(ValueError, match="stages"):
        load_episodes(p)


def test_duplicates_count_once_and_stage_names_must_agree():
    base = {"task": "t", "condition": "c", "policy": "p"}
    recs = [{**base, "episode": 0, "stages": {"a": False}}, {**base, "episode": 0, "stages": {"a": True}}]
    with pytest.warns(RuntimeWarning, match="recorded twice"):
        (r,) = summarize(recs)
    assert (r.final.k, r.final.n) == (1, 1)
    with pytest.raises(ValueError, match="differ"):
        summarize([{**base, "episode": 0, "stages": {"a": True}}, {**base, "episode": 1, "stages": {"b": True}}])


def test_write_report_makes_markdown_png_and_summary(tmp_path):
    recs = _records(np.random.default_rng(4))
    _write_jsonl(tmp_path / "episodes.jsonl", recs)
    rows = write_report(tmp_path, title="Synthetic")
    md = (tmp_path / "report.md").read_text()
    assert md.startswith("# Synthetic")
    assert "72.0% (36/50, 53.8–85.0)" in md  # place_coffee nominal msarnn, as the paper's Table III cell
    assert "48.0% (24/50, 31.1–65.3)" in md  # ACT's cell
    assert "| place_coffee | Low Light | 36.7% (11/30, 18.4–59.7) | – |" in md  # no ACT row there
    assert "coarse 45/50 · precise 36/50" in md
    png = (tmp_path / "report.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(summary["rows"]) == len(rows) == 4
    assert summary["rows"][0]["stages"][1] == {"name": "precise", "k": 36, "n": 50, "rate": 0.72,
                                               "lo": rows[0].final.lo, "hi": rows[0].final.hi}
    assert summary["overall"]["msarnn"]["k"] == 93
    assert not list(tmp_path.glob("*.tmp"))


def test_markdown_lists_missing_values_as_dashes():
    (r,) = summarize([{"task": "t", "condition": "c", "policy": "p", "episode": 0, "stages": {"s": False}}])
    md = to_markdown([r])
    assert "0.0% (0/1, 0.0–" in md and "| – | – |" in md


def test_empty_run_is_an_error(tmp_path):
    (tmp_path / "episodes.jsonl").write_text("")
    with pytest.raises(ValueError, match="no episodes"):
        write_report(tmp_path)


def test_body_contact_counts_episodes_and_is_a_dash_where_no_record_has_it(tmp_path):
    recs = [r for r in _records(np.random.default_rng(2)) if r["task"] == "take_kettle"]
    assert summarize(recs)[0].body_contact_episodes is None  # records from before the field
    for i, r in enumerate(recs):
        r["body_contact_steps"] = [0, 0, 7, 0, 12][i % 5]
    row = summarize(recs)[0]
    assert row.body_contact_episodes == 20  # 2 of every 5 of the 50 episodes
    assert "| 20 |" in to_markdown([row])
    recs[0]["body_contact_steps"] = -1
    _write_jsonl(tmp_path / "episodes.jsonl", recs)
    with pytest.raises(Exception, match="body_contact_steps"):
        load_episodes(tmp_path)
