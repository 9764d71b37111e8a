"""The report's table as one picture: bars per stage, Wilson whiskers, the paper's figure beside each
cell, 0% visible; and the paper's figures themselves, checked against each other."""
import cv2
import numpy as np
from matplotlib.figure import Figure

from studies.paper_figures import CONDITIONS, STAGES, TABLE2, TABLE3, TASKS, TRIALS, paper_stages
from studies.report import summarize, write_report
from studies.report_figure import STAGE_COLOURS, _cell, table_png


def _recs(task, cond, pol, ks: dict[str, int], n: int) -> list[dict]:
    return [{"task": task, "condition": cond, "policy": pol, "episode": e,
             "stages": {s: e < k for s, k in ks.items()}} for e in range(n)]


def test_the_paper_s_tables_agree_where_they_overlap_and_unknown_cells_have_none():
    for pol in set(TABLE2) & set(TABLE3):  # Table II's final stage is Table III's no-disturbance column
        for t in range(len(TASKS)):
            assert TABLE2[pol][t][1] / 100 == TABLE3[pol][t][0] / TRIALS[0]
    assert paper_stages("take_kettle", "nominal", "msa") == {"grasp": 0.96, "lift": 0.92}
    assert paper_stages("take_kettle", "low_light", "act_ap") == {"lift": 3 / 30}
    assert paper_stages("open_microwave", "nominal", "dp") == {"insert": 0.22, "pull": 0.14}
    assert paper_stages("take_kettle", "nominal", "expert") is None
    assert paper_stages("take_kettle", "start_100cm", "msa") is None and paper_stages("x", "nominal", "msa") is None
    assert CONDITIONS[0] == "nominal" and all(len(v) == 2 for v in STAGES.values())


def test_a_cell_draws_every_stage_its_interval_and_the_paper_s_rate():
    (row,) = summarize(_recs("place_coffee", "nominal", "msa", {"coarse": 45, "precise": 36}, 50))
    ax = Figure().add_subplot(1, 1, 1)
    _cell(ax, row)
    texts = [t.get_text() for t in ax.texts]
    assert texts == ["coarse 45/50 90%  paper 90%", "precise 36/50 72%  paper 72%"]
    diamonds = sorted(float(ln.get_xdata()[0]) for ln in ax.lines if ln.get_marker() == "D")
    assert diamonds == [72.0, 90.0]
    bars = sorted(p.get_width() for p in ax.patches)
    assert bars == [72.0, 90.0]


def test_a_zero_result_is_visible_and_a_missing_cell_says_not_run(tmp_path):
    """A 0/10 cell draws a tick of the success colour at 0 (a bar of width 0 would draw nothing):
    two tables of one layout (2 × 2 cells), one with a 0% cell where the other has "not run", differ
    by pixels of that colour."""
    msa = _recs("take_kettle", "nominal", "msa", {"grasp": 9, "lift": 8}, 10) \
        + _recs("take_kettle", "low_light", "msa", {"grasp": 9, "lift": 8}, 10)
    act_low = _recs("take_kettle", "low_light", "act", {"grasp": 0, "lift": 0}, 10)
    act_nominal = _recs("take_kettle", "nominal", "act", {"grasp": 0, "lift": 0}, 10)

    def pixels(rows) -> int:
        img = cv2.imdecode(np.frombuffer(table_png(rows), np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1].astype(int)
        rgb = np.array([int(STAGE_COLOURS[-1][i:i + 2], 16) for i in (1, 3, 5)])
        return int((np.abs(img - rgb).sum(axis=2) < 30).sum())

    with_zero, not_run = summarize(msa + act_nominal + act_low), summarize(msa + act_low)
    assert pixels(with_zero) > pixels(not_run) + 20
    ax = Figure().add_subplot(1, 1, 1)
    (act_zero,) = [r for r in with_zero if r.policy == "act" and r.condition == "nominal"]
    _cell(ax, act_zero)
    ticks = [ln for ln in ax.lines if ln.get_marker() == "|" and ln.get_color() in STAGE_COLOURS]  # not the caps
    assert len(ticks) == 2 and all(float(t.get_xdata()[0]) == 0.0 for t in ticks)
    assert ax.texts[1].get_text() == "lift 0/10 0%  paper 6%"
    whiskers = [c for c in ax.collections]  # errorbar's interval lines: 0 .. hi > 0, so visible
    assert whiskers and all(seg[1][0] > seg[0][0] for c in whiskers for seg in c.get_segments())


def test_report_md_embeds_the_picture(tmp_path):
    lines = _recs("take_kettle", "nominal", "msa", {"grasp": 9, "lift": 8}, 10)
    (tmp_path / "episodes.jsonl").write_text("".join(__import__("json").dumps(r) + "\n" for r in lines))
    write_report(tmp_path, title="T")
    md = (tmp_path / "report.md").read_text()
    assert "](report.png)" in md and (tmp_path / "report.png").read_bytes()[:4] == b"\x89PNG"
    assert md.index("](report.png)") > md.index("| **Overall** |")  # under the table it draws
