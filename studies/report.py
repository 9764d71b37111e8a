"""Statistics and reports of evaluation runs: `episodes.jsonl` -> report.md, report.png, summary.json.

    records = load_episodes("runs/table3")          # list[dict], one per episode
    rows = summarize(records)                       # list[Row]: task × condition × policy
    write_report("runs/table3")                     # report.md (embeds report.png: studies.report_figure) + summary.json
    wilson_interval(36, 50)                         # (0.538..., 0.850...): the paper's 99% intervals

`episodes.jsonl` holds one JSON object per line, one per finished episode (the record schema is in
docs/scenarios.md: task, condition, policy, episode, seed, stages {name: bool} in stage order,
movement_distance_m, latency_ms (list or {mean, std, n}) / latency_ms_mean, refused, clipped,
duration_s, ...). A truncated last line (a run killed mid-write) is ignored with a warning; any other
malformed line, and any field of the wrong type (a non-finite number, an episode index that is not
an integer >= 0, ...), is a `ReportError` naming the file, line and field. An episode recorded twice
(a resumed run) counts once, the later record winning.

Success of a stage is k/n episodes whose final flag for that stage is true; intervals are Wilson
score intervals (99% by default, as in the paper's Tables II and III). Movement distance and
latency are mean ± sample std: distance over episodes, latency over every forward pass (pooled).
"""
from __future__ import annotations

import json
import math
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable

from dataio.atomic import atomic_write_bytes
from dataio.errors import InputError, is_finite_number

EPISODES_FILE = "episodes.jsonl"
REQUIRED_FIELDS = ("task", "condition", "policy", "episode", "stages")
OPTIONAL_NUMBERS = ("movement_distance_m", "duration_s", "latency_ms_mean", "start_distance", "lateral_offset",
                    "arm_distance_rad", "tcp_distance_m")
OPTIONAL_STRINGS = ("label", "start_kind", "policy_ref", "video", "trace", "rerun")


class ReportError(InputError):
    """An episode log that cannot be read or holds a malformed record; names the file, line and field."""


# ----------------------------------------------------------------------------------------- Wilson
def normal_quantile(p: float) -> float:
    """Φ⁻¹(p) for 0 < p < 1: Newton's method on math.erf (|error| < 1e-12); no scipy needed."""
    if not 0.0 < p < 1.0:
        raise ValueError(f"normal_quantile: p must be in (0, 1), got {p}")
    if p < 0.5:
        return -normal_quantile(1.0 - p)
    z = math.sqrt(-2.0 * math.log(1.0 - p))  # a start close to the tail's solution
    for _ in range(100):
        err = 0.5 * math.erfc(-z / math.sqrt(2.0)) - p
        step = err / (math.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi))
        z -= step
        if abs(step) < 1e-14:
            break
    return z


def wilson_interval(k: int, n: int, confidence: float = 0.99) -> tuple[float, float]:
    """Wilson score interval (lo, hi) in 0..1 of k successes in n trials at `confidence`
    (two-sided; z = Φ⁻¹(1 - (1 - confidence)/2), 2.5758293035489 for 0.99)."""
    if isinstance(k, bool) or isinstance(n, bool) or int(k) != k or int(n) != n:
        raise ValueError(f"wilson_interval: k and n must be integers, got k={k!r}, n={n!r}")
    if n <= 0 or not 0 <= k <= n:
        raise ValueError(f"wilson_interval: need 0 <= k <= n and n > 0, got k={k}, n={n}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"wilson_interval: confidence must be in (0, 1), got {confidence}")
    z = normal_quantile(1.0 - (1.0 - confidence) / 2.0)
    p, z2 = k / n, z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / denom
    lo = 0.0 if k == 0 else max(0.0, centre - half)  # exact at the ends (centre == half there)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return lo, hi


# ---------------------------------------------------------------------------------------- loading
def load_episodes(run_dir: str | Path, required: tuple[str, ...] = REQUIRED_FIELDS) -> list[dict[str, Any]]:
    """Read `run_dir/episodes.jsonl` (or the file itself if a file is given); every record must hold
    the `required` fields, and every field it holds must have its type (ReportError otherwise)."""
    path = Path(run_dir)
    if path.is_dir():
        path = path / EPISODES_FILE
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ReportError(f"{path}: no such episode log (a run folder holds {EPISODES_FILE})") from None
    except OSError as e:
        raise ReportError(f"{path}: cannot read ({e.strerror or e})") from None
    cut = data.rfind(b"\n") + 1  # complete lines, then an unterminated rest (a kill may cut a character in two)
    try:
        text = data[:cut].decode("utf-8") + data[cut:].decode("utf-8", "replace")
    except UnicodeDecodeError as e:
        line = data[:e.start].count(b"\n") + 1
        raise ReportError(f"{path}:{line}: not UTF-8 text (byte offset {e.start})") from None
    lines = text.split("\n")
    complete = lines[-1] == ""  # the file ends with a newline: its last line was fully written
    if complete:
        lines.pop()
    records: list[dict[str, Any]] = []
    for no, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError as e:
            if no == len(lines) and not complete:
                warnings.warn(f"{path}:{no}: ignoring a truncated last line (a killed run?)", RuntimeWarning, stacklevel=2)
                break
            raise ReportError(f"{path}:{no}: not a JSON object: {e}") from None
        _check_record(rec, f"{path}:{no}", required)
        records.append(rec)
    return records


def _check_record(rec: Any, where: str, required: tuple[str, ...] = REQUIRED_FIELDS) -> None:
    """Every field `summarize` (and studies.analysis) reads has its type; ReportError names the field."""
    if not isinstance(rec, dict):
        raise ReportError(f"{where}: expected a JSON object, got {type(rec).__name__}")
    missing = [k for k in required if k not in rec]
    if missing:
        raise ReportError(f"{where}: missing field(s) {', '.join(missing)}; required: {', '.join(required)}")
    for k in ("task", "condition", "policy"):
        if k in rec and (not isinstance(rec[k], str) or not rec[k]):
            raise ReportError(f"{where}: field {k!r}: expected a non-empty string, got {rec[k]!r}")
    ep = rec.get("episode", 0)
    if not isinstance(ep, int) or isinstance(ep, bool) or not 0 <= ep < 2**63:
        raise ReportError(f"{where}: field 'episode': expected an integer >= 0, got {ep!r}")
    st = rec.get("stages", {"": True})
    if not isinstance(st, dict) or not st or not all(isinstance(v, bool) for v in st.values()):
        raise ReportError(f"{where}: 'stages' must be a non-empty object {{stage name: true/false}} in stage order")
    for k in OPTIONAL_NUMBERS:
        if rec.get(k) is not None and not is_finite_number(rec[k]):
            raise ReportError(f"{where}: field {k!r}: expected a finite number or null, got {rec[k]!r}")
    for k in OPTIONAL_STRINGS:
        if rec.get(k) is not None and not isinstance(rec[k], str):
            raise ReportError(f"{where}: field {k!r}: expected a string or null, got {rec[k]!r}")
    if rec.get("success") is not None and not isinstance(rec["success"], bool):
        raise ReportError(f"{where}: field 'success': expected true/false, got {rec['success']!r}")
    for k in ("refused", "clipped", "body_contact_steps"):
        v = rec.get(k)
        ok = v is None or isinstance(v, bool) or (isinstance(v, int) and 0 <= v < 2**63) or (isinstance(v, list) and k != "body_contact_steps")
        if not ok:
            raise ReportError(f"{where}: field {k!r}: expected a count (integer >= 0), got {v!r}")
    fps = rec.get("fingerprints")
    if fps is not None and (not isinstance(fps, dict) or not all(isinstance(v, str) for v in fps.values())):
        raise ReportError(f"{where}: field 'fingerprints': expected an object of strings "
                          f"{{policy, episode, study}} (studies.provenance), got {fps!r}")
    lat = rec.get("latency_ms")
    if lat is None:
        return
    if isinstance(lat, list):
        if not all(is_finite_number(x) for x in lat):
            raise ReportError(f"{where}: field 'latency_ms': expected a list of finite numbers")
    elif isinstance(lat, dict):
        if "mean" in lat and not is_finite_number(lat["mean"]):
            raise ReportError(f"{where}: field 'latency_ms.mean': expected a finite number, got {lat['mean']!r}")
        if not is_finite_number(lat.get("std", 0.0)) or lat.get("std", 0.0) < 0:
            raise ReportError(f"{where}: field 'latency_ms.std': expected a finite number >= 0, got {lat.get('std')!r}")
        n = lat.get("n", 1)
        if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n < 2**53:
            raise ReportError(f"{where}: field 'latency_ms.n': expected an integer >= 1, got {n!r}")
    else:
        raise ReportError(f"{where}: field 'latency_ms': expected a list of numbers or {{mean, std, n}}, got {lat!r}")


# -------------------------------------------------------------------------------------- summaries
@dataclass
class StageStat:
    name: str
    k: int
    n: int
    rate: float
    lo: float  # Wilson interval, 0..1
    hi: float


@dataclass
class Row:
    """One task × condition × policy. `stages` in stage order; the last one is the task's success."""

    task: str
    condition: str
    label: str
    policy: str
    n: int
    stages: list[StageStat]
    movement_mean_m: float | None = None
    movement_std_m: float | None = None
    latency_mean_ms: float | None = None
    latency_std_ms: float | None = None
    refused: int = 0                   # total refused commands
    clipped: int = 0                   # total clipped commands
    body_contact_episodes: int | None = None  # episodes whose robot body touched the furniture (None: not recorded)
    duration_mean_s: float | None = None
    by_start: dict[str, list[int]] = field(default_factory=dict)  # start_kind -> [k, n] of the final stage
    fingerprints: dict[str, list[str]] = field(default_factory=dict)  # "policy" / "study" -> the distinct ones

    @property
    def final(self) -> StageStat:
        return self.stages[-1]


def _mean_std(xs: list[float]) -> tuple[float | None, float | None]:
    if not xs:
        return None, None
    m = sum(xs) / len(xs)
    s = math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1)) if len(xs) > 1 else 0.0
    return m, s


def _latency_moments(rec: dict) -> tuple[int, float, float] | None:
    """(count, sum, sum of squares) of one episode's per-pass latencies [ms], or None."""
    lat = rec.get("latency_ms")
    if isinstance(lat, list) and lat:
        xs = [float(x) for x in lat]
        return len(xs), sum(xs), sum(x * x for x in xs)
    if isinstance(lat, dict) and "mean" in lat:
        n, m, s = int(lat.get("n", 1)), float(lat["mean"]), float(lat.get("std", 0.0))
        return n, n * m, (n - 1) * s * s + n * m * m
    if rec.get("latency_ms_mean") is not None:
        m = float(rec["latency_ms_mean"])
        return 1, m, m * m
    return None


def _count(v: Any) -> int:
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, (int, float)):
        return int(v)
    if isinstance(v, list):
        return sum(bool(x) for x in v)
    return 0


def summarize(records: Iterable[dict[str, Any]], confidence: float = 0.99) -> list[Row]:
    """Group records by (task, condition, policy) in order of first appearance and count stages."""
    groups: dict[tuple[str, str, str], dict[int, dict]] = {}
    for rec in records:
        key = (str(rec["task"]), str(rec["condition"]), str(rec["policy"]))
        eps = groups.setdefault(key, {})
        if rec["episode"] in eps:
            warnings.warn(f"{key} episode {rec['episode']} recorded twice; using the later record", RuntimeWarning, stacklevel=2)
        eps[rec["episode"]] = rec
    rows = []
    for (task, cond, pol), eps in groups.items():
        recs = [eps[e] for e in sorted(eps)]
        names = list(recs[0]["stages"])
        for r in recs:
            if list(r["stages"]) != names:
                raise ReportError(f"{task}/{cond}/{pol} episode {r['episode']}: stages {list(r['stages'])} "
                                 f"differ from {names} of episode {recs[0]['episode']}")
        n = len(recs)
        stages = []
        for s in names:
            k = sum(r["stages"][s] for r in recs)
            lo, hi = wilson_interval(k, n, confidence)
            stages.append(StageStat(s, k, n, k / n, lo, hi))
        move = [float(r["movement_distance_m"]) for r in recs if r.get("movement_distance_m") is not None]
        mm, ms = _mean_std(move)
        moments = [m for m in (_latency_moments(r) for r in recs) if m is not None]
        lm = ls = None
        if moments:
            cnt, s1, s2 = (sum(m[i] for m in moments) for i in range(3))
            lm = s1 / cnt
            ls = math.sqrt(max(0.0, (s2 - cnt * lm * lm) / (cnt - 1))) if cnt > 1 else 0.0
        dm, _ = _mean_std([float(r["duration_s"]) for r in recs if r.get("duration_s") is not None])
        by_start: dict[str, list[int]] = {}
        for r in recs:
            if r.get("start_kind") is not None:
                kn = by_start.setdefault(str(r["start_kind"]), [0, 0])
                kn[0] += bool(r["stages"][names[-1]])
                kn[1] += 1
        fps = {k: sorted({r["fingerprints"][k] for r in recs if k in (r.get("fingerprints") or {})})
               for k in ("policy", "study")}
        rows.append(Row(task=task, condition=cond, label=str(recs[0].get("label", cond)), policy=pol, n=n,
                        stages=stages, movement_mean_m=mm, movement_std_m=ms, latency_mean_ms=lm,
                        latency_std_ms=ls, refused=sum(_count(r.get("refused")) for r in recs),
                        clipped=sum(_count(r.get("clipped")) for r in recs), duration_mean_s=dm,
                        body_contact_episodes=(sum(bool(r["body_contact_steps"]) for r in recs)
                                               if any(r.get("body_contact_steps") is not None for r in recs) else None),
                        by_start=by_start, fingerprints=fps))
    return rows


def overall(rows: list[Row], policy: str, confidence: float = 0.99) -> StageStat:
    """Final-stage successes pooled over every row of `policy` (the paper's "Overall Avg.")."""
    sel = [r for r in rows if r.policy == policy]
    k, n = sum(r.final.k for r in sel), sum(r.final.n for r in sel)
    lo, hi = wilson_interval(k, n, confidence)
    return StageStat("overall", k, n, k / n, lo, hi)


# ---------------------------------------------------------------------------------------- writing
def _pm(m: float | None, s: float | None, scale: float = 1.0) -> str:
    return "–" if m is None else f"{m * scale:.1f} ± {s * scale:.1f}"


def _cell(s: StageStat) -> str:
    return f"{100 * s.rate:.1f}% ({s.k}/{s.n}, {100 * s.lo:.1f}–{100 * s.hi:.1f})"


def to_markdown(rows: list[Row], title: str = "Evaluation report", confidence: float = 0.99,
                figure: str | None = None) -> str:
    """The report as markdown; `figure`: a picture of the table (studies.report_figure) to embed under it."""
    ci = f"{100 * confidence:g}% CI"
    out = [f"# {title}", "",
           f"Success: k/n episodes whose final stage flag is true, with the Wilson {ci}. Movement: path length "
           "the robot base travelled (cm, mean ± std over episodes). Latency: policy forward pass (ms, "
           "mean ± std over passes). Body contact: episodes in which the robot's chassis, torso or head touched the "
           "table or a task object (twin-only; – where not recorded).", ""]
    policies = list(dict.fromkeys(r.policy for r in rows))
    cells = {(r.task, r.condition, r.policy): r for r in rows}
    pairs = list(dict.fromkeys((r.task, r.condition) for r in rows))
    out += [f"## Final-stage success rate (k/n, {ci})", "",
            "| Task | Condition | " + " | ".join(policies) + " |",
            "|---|---|" + "---|" * len(policies)]
    for task, cond in pairs:
        label = next(r.label for r in rows if (r.task, r.condition) == (task, cond))
        vals = [_cell(cells[(task, cond, p)].final) if (task, cond, p) in cells else "–" for p in policies]
        out.append(f"| {task} | {label} | " + " | ".join(vals) + " |")
    out.append("| **Overall** | | " + " | ".join(_cell(overall(rows, p, confidence)) for p in policies) + " |")
    if figure is not None:
        out += ["", f"![Every cell per stage: success, the Wilson {ci}, k/n and the paper's rate]({figure})", "",
                "Bars: success per stage (a tick at 0 marks 0%); whiskers: the Wilson interval; white diamonds: "
                "the paper's rate for that cell and stage (Tables II and III), where it gives one."]
    out += ["", "## Per stage, movement and latency", "",
            "| Task | Condition | Policy | Stages (k/n) | Success (k/n, " + ci + ") | Movement (cm) | Latency (ms) | Refused | Clipped | Body contact (episodes) | Start kinds (k/n) |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        stages = " · ".join(f"{s.name} {s.k}/{s.n}" for s in r.stages)
        starts = " · ".join(f"{k} {v[0]}/{v[1]}" for k, v in r.by_start.items()) or "–"
        out.append(f"| {r.task} | {r.label} | {r.policy} | {stages} | {_cell(r.final)} | "
                   f"{_pm(r.movement_mean_m, r.movement_std_m, 100.0)} | {_pm(r.latency_mean_ms, r.latency_std_ms)} | "
                   f"{r.refused} | {r.clipped} | {'–' if r.body_contact_episodes is None else r.body_contact_episodes} | {starts} |")
    out += ["", "## Fingerprints", "",
            "What produced each row's records (studies.provenance): the policy (checkpoint content hash, or the "
            "expert and the project version) and the study file. More than one in a cell means the row mixes runs.", "",
            "| Task | Condition | Policy | Policy fingerprint | Study fingerprint |", "|---|---|---|---|---|"]
    for r in rows:
        cells = [_fingerprint_cell(r.fingerprints.get(k, [])) for k in ("policy", "study")]
        out.append(f"| {r.task} | {r.label} | {r.policy} | {cells[0]} | {cells[1]} |")
    return "\n".join(out) + "\n"


def _fingerprint_cell(fps: list[str]) -> str:
    if not fps:
        return "– (records without fingerprints)"
    return " · ".join(fps) + (f" (**{len(fps)} different**)" if len(fps) > 1 else "")


def write_report(run_dir: str | Path, title: str | None = None, confidence: float = 0.99) -> list[Row]:
    """Summarize `run_dir/episodes.jsonl` into report.md, report.png (the table as one picture, embedded
    in report.md) and summary.json beside it."""
    run_dir = Path(run_dir)
    rows = summarize(load_episodes(run_dir), confidence)
    if not rows:
        raise ReportError(f"{run_dir / EPISODES_FILE}: no episodes to report")
    title = title or f"Evaluation report: {run_dir.name}"
    from studies.report_figure import table_png

    atomic_write_bytes(run_dir / "report.png", table_png(rows, title, confidence))
    atomic_write_bytes(run_dir / "report.md", to_markdown(rows, title, confidence, figure="report.png").encode("utf-8"))
    summary = {"confidence": confidence, "rows": [asdict(r) for r in rows],
               "overall": {p: asdict(overall(rows, p, confidence)) for p in dict.fromkeys(r.policy for r in rows)}}
    atomic_write_bytes(run_dir / "summary.json", (json.dumps(summary, indent=1) + "\n").encode("utf-8"))
    return rows
