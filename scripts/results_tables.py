#!/usr/bin/env python3
"""Print the markdown tables of docs/results.md from sweep run folders (nothing typed by hand).

    .venv/bin/python scripts/results_tables.py --table3 runs/table3 --distance runs/distance --ablations runs/ablations
    .venv/bin/python scripts/results_tables.py --look runs/look/*.json          # `msarnn look --out` reports
    .venv/bin/python scripts/results_tables.py --curve runs/curve              # success against training time
    .venv/bin/python scripts/results_tables.py --validation runs/val-a runs/val-b   # one checkpoint per folder
    .venv/bin/python scripts/results_tables.py --table3 runs/table3 --baselines runs/baselines-take_kettle runs/baselines-open_microwave

Every cell is k/n, rate and the 99% Wilson interval of the final stage (stage 1 beside it where the
paper's Table II gives it), computed by `studies.report.summarize` from the episodes.jsonl records.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from studies.report import StageStat, load_episodes, summarize, wilson_interval

TASKS = ("place_coffee", "open_microwave", "take_kettle", "retrieve_clothing")
DISTURBANCES = ("visual_distractor", "low_light", "unseen_background")


def cell(s: StageStat) -> str:
    return f"{100 * s.rate:.1f}% ({s.k}/{s.n}, {100 * s.lo:.1f}–{100 * s.hi:.1f})"


def pooled(stats: list[StageStat]) -> str:
    k, n = sum(s.k for s in stats), sum(s.n for s in stats)
    if n == 0:
        return "–"
    lo, hi = wilson_interval(k, n)
    return cell(StageStat("pooled", k, n, k / n, lo, hi))


def rows_of(run: Path | list[Path]) -> dict:
    """(task, condition, policy) -> summary row, over one sweep folder or several (e.g. one per task)."""
    runs = run if isinstance(run, list) else [run]
    return {(r.task, r.condition, r.policy): r for one in runs for r in summarize(load_episodes(one))}


def table3(run: Path, policy: str) -> list[str]:
    rows = rows_of(run)
    conds = ("nominal",) + DISTURBANCES
    out = ["| task | no disturbance | visual distractor | low light | unseen background | disturbances pooled |",
           "|---|---|---|---|---|---|"]
    allrows, dist = [], []
    for t in TASKS:
        cells = []
        for c in conds:
            r = rows.get((t, c, policy))
            cells.append(cell(r.final) if r else "–")
            if r:
                allrows.append(r.final)
                if c != "nominal":
                    dist.append(r.final)
        d = [rows[(t, c, policy)].final for c in DISTURBANCES if (t, c, policy) in rows]
        out.append(f"| {t} | " + " | ".join(cells) + f" | {pooled(d)} |")
    out.append(f"| **all tasks** | {pooled([rows[(t, 'nominal', policy)].final for t in TASKS if (t, 'nominal', policy) in rows])} | "
               + " | ".join(pooled([rows[(t, c, policy)].final for t in TASKS if (t, c, policy) in rows]) for c in DISTURBANCES)
               + f" | {pooled(dist)} |")
    out.append(f"\nAll {sum(s.n for s in allrows)} episodes pooled (the paper's Table III \"Overall Avg.\"): {pooled(allrows)}")
    return out


STAGE_HEADER = ["| task | policy | stages (k/n) | final (k/n, 99% CI) | taught / unseen starts | movement (cm) | latency (ms) | clipped / episode |",
                "|---|---|---|---|---|---|---|---|"]


def stage_row(task: str, policy: str, r) -> str:
    """One row of STAGE_HEADER's table: stages, final success, per start, movement, latency, clipping."""
    st = " · ".join(f"{s.name} {s.k}/{s.n}" for s in r.stages)
    starts = " · ".join(f"{k} {v[0]}/{v[1]}" for k, v in r.by_start.items())
    mv = f"{100 * r.movement_mean_m:.1f} ± {100 * r.movement_std_m:.1f}" if r.movement_mean_m is not None else "–"
    lat = f"{r.latency_mean_ms:.1f} ± {r.latency_std_ms:.1f}" if r.latency_mean_ms is not None else "–"
    return f"| {task} | {policy} | {st} | {cell(r.final)} | {starts} | {mv} | {lat} | {r.clipped / r.n:.1f} |"


def stages_table(run: Path, policies: list[str], condition: str = "nominal") -> list[str]:
    rows = rows_of(run)
    return STAGE_HEADER + [stage_row(t, p, rows[(t, condition, p)])
                           for t in TASKS for p in policies if rows.get((t, condition, p))]


DISTANCES = ("nominal", "distance_100", "distance_150")


def distance_table(run: Path, policy: str) -> list[str]:
    """Final success per start distance; POLICY may list several (msa,act,dp): one row per task and
    policy, for the tasks the sweep ran, with each cell's median base movement."""
    rows = rows_of(run)
    policies = policy.split(",")
    if len(policies) == 1:
        out = ["| task | 50 cm (trained) | 100 cm | 150 cm |", "|---|---|---|---|"]
        for t in TASKS:
            cells = [cell(rows[(t, c, policy)].final) if (t, c, policy) in rows else "–" for c in DISTANCES]
            out.append(f"| {t} | " + " | ".join(cells) + " |")
        return out
    missing = [p for p in policies if not any(k[2] == p for k in rows)]
    if missing:
        raise SystemExit(f"{run}: no records of policy {', '.join(missing)}; "
                         f"it holds {', '.join(sorted({k[2] for k in rows}))}")
    out = ["| task | policy | 50 cm | 100 cm | 150 cm | base movement 50 / 100 / 150 cm (m, mean) |", "|---|---|---|---|---|---|"]
    for t in TASKS:
        for p in policies:
            cells = [rows.get((t, c, p)) for c in DISTANCES]
            if not any(cells):
                continue
            mv = " / ".join(f"{r.movement_mean_m:.2f}" if r and r.movement_mean_m is not None else "–" for r in cells)
            out.append(f"| {t} | {p} | " + " | ".join(cell(r.final) if r else "–" for r in cells) + f" | {mv} |")
    return out


def ablation_table(run: Path, tasks: list[str], policies: list[str]) -> list[str]:
    rows = rows_of(run)
    conds = sorted({c for (_, c, _) in rows}, key=lambda c: (c != "nominal", c.startswith("distance"), c))
    out = ["| task | condition | " + " | ".join(policies) + " |", "|---|---|" + "---|" * len(policies)]
    for t in tasks:
        for c in conds:
            if not any((t, c, p) in rows for p in policies):
                continue
            out.append(f"| {t} | {c} | " + " | ".join(cell(rows[(t, c, p)].final) if (t, c, p) in rows else "–"
                                                        for p in policies) + " |")
    for label, sel in (("nominal, all tasks", lambda c: c == "nominal"),
                       ("every condition, all tasks", lambda c: True)):
        out.append(f"| **pooled** | {label} | " + " | ".join(
            pooled([rows[(t, c, p)].final for t in tasks for c in conds if sel(c) and (t, c, p) in rows])
            for p in policies) + " |")
    return out


BASELINE_TASKS = ("take_kettle", "open_microwave")
BASELINE_POLICIES = ("msa", "act", "act_ap", "dp", "act_4400")  # act_4400: ACT at 4x the steps (budget check)


def baseline_rows(msa_run: Path | None, runs: list[Path]) -> dict:
    """(task, condition, policy) → row over the msa sweep (Table III protocol) and the baseline sweeps."""
    records = [r for run in runs for r in load_episodes(run)]
    if msa_run is not None:
        records += [r for r in load_episodes(msa_run) if r["policy"] == "msa" and r["task"] in BASELINE_TASKS]
    return {(r.task, r.condition, r.policy): r for r in summarize(records)}


def baseline_table(msa_run: Path | None, runs: list[Path]) -> list[str]:
    """MSARNN beside ACT, ACT+AP and DP: one row per task and condition, pooled rows per protocol."""
    rows = baseline_rows(msa_run, runs)
    pols = [p for p in BASELINE_POLICIES if any(k[2] == p for k in rows)]
    out = ["| task | condition | " + " | ".join(pols) + " |", "|---|---|" + "---|" * len(pols)]
    conds = ("nominal",) + DISTURBANCES
    for t in BASELINE_TASKS:
        for c in conds:
            out.append(f"| {t} | {c} | " + " | ".join(cell(rows[(t, c, p)].final) if (t, c, p) in rows else "–"
                                                      for p in pols) + " |")
    for label, sel in (("nominal (Table II)", ("nominal",)), ("disturbances (Table III)", DISTURBANCES),
                       ("all conditions", conds)):
        out.append(f"| **both tasks** | {label} | " + " | ".join(
            pooled([rows[(t, c, p)].final for t in BASELINE_TASKS for c in sel if (t, c, p) in rows]) for p in pols) + " |")
    return out


def baseline_stages(msa_run: Path | None, runs: list[Path]) -> list[str]:
    """Nominal condition per stage (Table II's columns), movement and latency for every policy."""
    rows = baseline_rows(msa_run, runs)
    return STAGE_HEADER + [stage_row(t, p, rows[(t, "nominal", p)])
                           for t in BASELINE_TASKS for p in BASELINE_POLICIES if rows.get((t, "nominal", p))]


def look_table(files: list[Path]) -> list[str]:
    """One row per `msarnn look --out` report: the object swap, tracking and closed-loop figures."""
    import json

    out = ["| checkpoint | task | verdict | swap ratio | direction | t=0 point / object shift (px) | tracking error (px) | "
           "tracking col. corr. | depth swap ratio / direction | random starts (k/n, 99% CI) |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for f in files:
        r = json.loads(Path(f).read_text())
        s, c = r["summary"], r.get("closed_loop")
        cl = (f"{c['k']}/{c['n']} ({100 * c['wilson99'][0]:.0f}–{100 * c['wilson99'][1]:.0f}%)" if c else "–")
        d = (r.get("depth") or {}).get("summary")  # reports written before the depth swap have none
        depth = f"{d['ratio_median']:.3f} / {d['direction_median']:+.2f}" if d else "–"
        out.append(f"| `{Path(r['checkpoint']).as_posix().split('/work/main/')[-1]}` | {r['task']} | {s['verdict']} | "
                   f"{s['ratio_median']:.3f} | {s['direction_median']:+.2f} | {s['t0_point_shift_px_median']:.2f} / "
                   f"{s['t0_keypoint_shift_px_median']:.1f} | {s['tracking_px_error_median']:.1f} | "
                   f"{s['tracking_corr_col_median']:+.2f} | {depth} | {cl} |")
    return out


def curve_table(run: Path) -> list[str]:
    """Success against training steps: one policy per checkpoint step (policy names `step_XXXXXXXX`),
    with the training minutes read from the run's losses.csv when the record names the run."""
    import csv
    import json

    rows = summarize(load_episodes(run))
    minutes = {}
    meta = run / "curve.json"
    if meta.exists():
        info = json.loads(meta.read_text())
        with open(Path(info["run"]) / "losses.csv", newline="") as f:
            train = [r for r in csv.DictReader(f) if r["split"] == "train" and r["sec_per_step"]]
        # cumulative logged step time (elapsed_s restarts with each resumed session)
        total, prev, cum = 0.0, 0, []
        for r in train:
            step = int(r["step"])
            total += float(r["sec_per_step"]) * (step - prev)
            prev = step
            cum.append((step, total / 60))
        for s in {int(p.split("_")[-1]) for p in (r.policy for r in rows) if p.split("_")[-1].isdigit()}:
            below = [m for st, m in cum if st <= s]
            if below:
                minutes[s] = below[-1]
    out = ["| checkpoint step | training minutes | condition | final stage (k/n, 99% CI) |", "|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r.policy, r.condition)):
        step = int(r.policy.split("_")[-1]) if r.policy.split("_")[-1].isdigit() else None
        mins = f"{minutes[step]:.0f}" if step in minutes else "–"
        out.append(f"| {step if step is not None else r.policy} | {mins} | {r.condition} | {cell(r.final)} |")
    return out


def validation_table(runs: list[Path]) -> list[str]:
    """One row per evaluation folder (one checkpoint each, e.g. `msarnn eval --scenario .../validation.toml`)."""
    import json
    import statistics

    out = ["| evaluation folder | policy | condition | final stage (k/n, 99% CI) | closest approach of the failures (median cm) |",
           "|---|---|---|---|---|"]
    for run in runs:
        records = [json.loads(line) for line in (run / "episodes.jsonl").read_text().splitlines() if line.strip()]
        for (task, cond, pol), r in sorted(rows_of(run).items()):
            miss = [e["closest_keypoint_m"] for e in records if e.get("policy") == pol and e.get("condition") == cond
                    and not e["success"] and e.get("closest_keypoint_m") is not None]
            closest = f"{100 * statistics.median(miss):.1f} ({len(miss)} failures)" if miss else "–"
            out.append(f"| `{run.as_posix()}` | {pol} | {task} {cond} | {cell(r.final)} | {closest} |")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--table3", type=Path)
    ap.add_argument("--distance", type=Path)
    ap.add_argument("--ablations", type=Path, nargs="+", help="ablation sweep folders (one or one per task)")
    ap.add_argument("--look", type=Path, nargs="+")
    ap.add_argument("--curve", type=Path)
    ap.add_argument("--validation", type=Path, nargs="+", help="evaluation folders of one checkpoint each")
    ap.add_argument("--policy", default="msa", help="the policy of the tables; --distance takes several: msa,act,dp")
    ap.add_argument("--baselines", type=Path, nargs="+",
                    help="baseline sweep folders (runs/baselines-<task>); with --table3 the msa rows come from there")
    args = ap.parse_args()
    if args.baselines:
        print("### MSARNN and the baselines (take_kettle, open_microwave)\n")
        print("\n".join(baseline_table(args.table3, args.baselines)))
        print("\n### Nominal condition per stage, movement, latency\n")
        print("\n".join(baseline_stages(args.table3, args.baselines)))
        return
    if args.look:
        print("### Does it look (`msarnn look`)\n")
        print("\n".join(look_table(args.look)))
    if args.validation:
        print("\n### Validation episodes\n")
        print("\n".join(validation_table(args.validation)))
    if args.curve:
        print("\n### Learning curve\n")
        print("\n".join(curve_table(args.curve)))
    if args.table3:
        print("### Table III protocol\n")
        print("\n".join(table3(args.table3, args.policy)))
        print("\n### Nominal condition, per stage\n")
        print("\n".join(stages_table(args.table3, [args.policy])))
    if args.distance:
        print("\n### Start distance\n")
        print("\n".join(distance_table(args.distance, args.policy)))
    if args.ablations:
        tasks = [t for t in TASKS if any(k[0] == t for k in rows_of(args.ablations))]
        print("\n### Ablations\n")
        print("\n".join(ablation_table(args.ablations, tasks, ["msa", "sa", "mono"])))
        print("\n### Ablations, nominal, per stage\n")
        print("\n".join(stages_table(args.ablations, ["msa", "sa", "mono"])))


if __name__ == "__main__":
    main()
