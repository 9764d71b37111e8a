"""The report's table as one picture: per cell (task × condition, policy) a bar per stage, its Wilson
interval, k/n, and the paper's figure beside it.

    png = table_png(summarize(load_episodes("runs/table3")), title="Sweep table3")   # PNG bytes

Rows are the report table's rows (task × condition, in order of first appearance), columns its
policies. In a cell each stage is one horizontal bar (the success rate, 0..100%), the black whisker
its Wilson interval at the report's confidence, the text k/n and the rate, and a white diamond the
paper's rate of that stage where the paper reports it (studies.paper_figures; "paper –" where it
does not). A 0% bar is drawn as a tick at 0 and its interval still shows, so an empty result reads
as measured, not as missing; a cell the sweep did not run says "not run".
"""
from __future__ import annotations

import io

from studies.paper_figures import paper_stages

STAGE_COLOURS = ("#9ecae1", "#3182bd", "#08519c")  # earlier stages lighter; the last (success) darkest


def _colour(i: int, n: int) -> str:
    return STAGE_COLOURS[-1] if i == n - 1 else STAGE_COLOURS[min(i, len(STAGE_COLOURS) - 2)]


def _cell(ax, row) -> None:
    n = len(row.stages)
    paper = paper_stages(row.task, row.condition, row.policy) or {}
    for i, s in enumerate(row.stages):
        y, pct, colour = n - 1 - i, 100 * s.rate, _colour(i, n)
        ax.barh(y, pct, height=0.6, color=colour)
        ax.plot([0], [y], marker="|", markersize=14, markeredgewidth=2.5, color=colour)  # 0% stays visible
        ax.errorbar([pct], [y], xerr=[[pct - 100 * s.lo], [100 * s.hi - pct]], fmt="none", ecolor="black",
                    elinewidth=1, capsize=3)
        ref = paper.get(s.name)
        if ref is not None:
            ax.plot([100 * ref], [y], marker="D", markersize=6, markerfacecolor="white", markeredgecolor="black")
        ax.text(1.03, y, f"{s.name} {s.k}/{s.n} {pct:.0f}%  paper {'–' if ref is None else f'{100 * ref:.0f}%'}",
                transform=ax.get_yaxis_transform(), va="center", fontsize=7, clip_on=False)
    ax.set_ylim(-0.6, n - 0.4)


def table_png(rows, title: str = "Success per stage", confidence: float = 0.99) -> bytes:
    """The report table (studies.report.Row list) as one PNG (module docstring)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if not rows:
        raise ValueError("table_png: no rows to draw")
    policies = list(dict.fromkeys(r.policy for r in rows))
    pairs = list(dict.fromkeys((r.task, r.condition) for r in rows))
    cells = {(r.task, r.condition, r.policy): r for r in rows}
    labels = {(r.task, r.condition): r.label for r in rows}
    stages = max(len(r.stages) for r in rows)
    legend_cols = 4 if len(policies) > 1 else 2  # one policy's figure is too narrow for the legend in one row
    legend_h = 0.0 if legend_cols == 4 else 0.2
    fig = Figure(figsize=(1.8 + 4.6 * len(policies), 1.2 + legend_h + (0.32 * stages + 0.45) * len(pairs)))
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(len(pairs), len(policies), left=1.5 / fig.get_figwidth(), right=0.99 - 2.0 / fig.get_figwidth(),
                            top=1 - (0.9 + legend_h) / fig.get_figheight(), bottom=0.45 / fig.get_figheight(),
                            wspace=2.2 / 2.6, hspace=0.45)
    for i, pair in enumerate(pairs):
        for j, pol in enumerate(policies):
            ax = fig.add_subplot(grid[i, j])
            ax.set_xlim(-3, 103)
            ax.set_yticks([])
            ax.tick_params(axis="x", labelsize=6, labelbottom=i == len(pairs) - 1)
            ax.set_xticks([0, 25, 50, 75, 100])
            ax.grid(axis="x", linewidth=0.3, alpha=0.6)
            if i == 0:
                ax.set_title(pol, fontsize=9, fontweight="bold")
            if j == 0:
                ax.set_ylabel(f"{pair[0]}\n{labels[pair]}", fontsize=7, rotation=0, ha="right", va="center")
            row = cells.get((*pair, pol))
            if row is None:
                ax.text(50, 0.5, "not run", ha="center", va="center", fontsize=7, color="grey", transform=ax.transData)
                ax.set_ylim(0, 1)
                continue
            _cell(ax, row)
    legend = [Patch(color=STAGE_COLOURS[-1], label="success rate of a stage (%)"),
              Line2D([], [], color="black", marker="|", markersize=8, linewidth=1,
                     label=f"Wilson {100 * confidence:g}% interval"),
              Line2D([], [], linestyle="none", marker="D", markerfacecolor="white", markeredgecolor="black",
                     label="the paper's rate (Tables II, III)"),
              Line2D([], [], linestyle="none", marker="|", markersize=10, markeredgewidth=2.5,
                     color=STAGE_COLOURS[-1], label="tick at 0: a 0% result")]
    fig.legend(handles=legend, loc="upper center", ncol=legend_cols, fontsize=7, frameon=False,
               bbox_to_anchor=(0.5, 1 - 0.35 / fig.get_figheight()))
    fig.suptitle(title, fontsize=10, y=1 - 0.08 / fig.get_figheight(), va="top")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()
