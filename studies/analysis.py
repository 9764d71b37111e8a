"""Internal-representation analysis: PCA of the low-level motor LSTM's hidden states (paper Fig. 10).

    eps = load_traces(["runs/pca"], task="place_coffee")        # from `msarnn sweep --traces`
    result = motor_state_pca(eps["msa"])                         # one policy's episodes
    plot_pca({"msa": result, ...}, "docs/results/pca.png")

Each episode trace holds h_motor (T, H): the motor LSTM's hidden state after step t. The PCA is
fitted per policy on every state of every episode of that policy (the paper plots each model in
its own PC space). Beside the picture, one number says how well the state encodes where the
object is relative to the robot, which the paper argues from the picture: a least-squares map from
the episode's mean PC1/PC2 coordinates over its first `window` steps to the start's lateral offset
(the robot's start beside the scene, i.e. the object's position as the robot sees it), fitted on the
taught starts only, then applied to the unseen (centre) starts. Small error on unseen starts is
the paper's "hidden states of unseen positions lie between those of the left and right positions".
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


TRACE_RECORD_FIELDS = ("task", "condition", "policy", "episode")


@dataclass(frozen=True)
class EpisodeTrace:
    policy: str
    task: str
    condition: str
    episode: int
    start_kind: str          # "taught" | "unseen"
    lateral_offset: float    # m, the robot's lateral start offset (the object's position relative to it)
    success: bool
    h_motor: np.ndarray      # (T, H)


@dataclass(frozen=True)
class PCAResult:
    episodes: list[EpisodeTrace]
    coords: list[np.ndarray]      # per episode (T, 2): PC1, PC2
    explained: np.ndarray         # (2,) explained variance ratio of PC1, PC2
    r2_taught: float              # R² of the offset fit on the taught starts (in-sample)
    unseen_mae_m: float | None    # mean |offset error| on the unseen starts (None without any)
    unseen_span_m: float | None   # the spread of the taught offsets, for scale


def load_traces(run_dirs: list[str | Path], task: str | None = None, condition: str | None = None,
                episodes: int | None = None) -> dict[str, list[EpisodeTrace]]:
    """Episodes with a motor-LSTM trace from the episodes.jsonl of each run folder, by policy name;
    `episodes`: only episode indices below it (the same scenes for every policy)."""
    from studies.report import ReportError, load_episodes

    out: dict[str, list[EpisodeTrace]] = {}
    for run in map(Path, run_dirs):
        log = run / "episodes.jsonl"
        if not log.exists():
            raise FileNotFoundError(f"{log}: no episodes.jsonl (run `msarnn sweep ... --traces --out {run}` first)")
        for no, rec in enumerate(load_episodes(log, required=TRACE_RECORD_FIELDS), start=1):  # validated (studies.report)
            if not rec.get("trace") or (task and rec["task"] != task) or (condition and rec["condition"] != condition):
                continue
            if episodes is not None and rec["episode"] >= episodes:
                continue
            for k in ("start_kind", "lateral_offset", "success"):
                if rec.get(k) is None:
                    raise ReportError(f"{log}: record {no} (episode {rec['episode']}): field {k!r} is missing; "
                                      f"a traced episode needs start_kind, lateral_offset and success")
            path = Path(rec["trace"])
            if not path.is_absolute() and not path.exists():
                path = run / "traces" / path.name
            h = read_trace(path, "h_motor")
            if h is None:
                continue  # the expert has no LSTM
            out.setdefault(rec["policy"], []).append(EpisodeTrace(
                rec["policy"], rec["task"], rec["condition"], int(rec["episode"]), rec["start_kind"],
                float(rec["lateral_offset"]), bool(rec["success"]), h))
    for name, eps in out.items():
        eps.sort(key=lambda e: (e.task, e.condition, e.episode))
        sizes = sorted({e.h_motor.shape[1] for e in eps})
        if len(sizes) > 1:
            raise ReportError(f"policy {name!r}: its traces have motor-LSTM sizes {sizes}; one policy name must "
                              f"mean one model (run folders {', '.join(map(str, run_dirs))})")
    return out


def why_no_traces(run_dirs: list[str | Path], task: str, condition: str | None = None,
                  episodes: int | None = None) -> str:
    """Why `load_traces` found nothing, naming what the run folders do hold: no episode of the task
    (the tasks there), none of the condition (the conditions there), none traced, or only policies
    without a motor LSTM (the expert, the baselines)."""
    from studies.report import load_episodes

    recs = [r for run in map(Path, run_dirs) for r in load_episodes(run, required=TRACE_RECORD_FIELDS)]
    where = ", ".join(map(str, run_dirs))
    tasks = sorted({r["task"] for r in recs})
    if task not in tasks:
        return f"no episodes of task {task!r} in {where}; the tasks there: {', '.join(tasks) or '(none)'}"
    recs = [r for r in recs if r["task"] == task]
    conditions = sorted({r["condition"] for r in recs})
    if condition is not None and condition not in conditions:
        return (f"no episodes of condition {condition!r} of task {task!r} in {where}; "
                f"its conditions there: {', '.join(conditions)}")
    recs = [r for r in recs if condition is None or r["condition"] == condition]
    if episodes is not None and not any(r["episode"] < episodes for r in recs):
        return f"no episode index below --episodes {episodes} of task {task!r} in {where}"
    if not any(r.get("trace") for r in recs):
        return f"the episodes of task {task!r} in {where} have no traces (run the sweep with --traces)"
    policies = sorted({r["policy"] for r in recs if r.get("trace")})
    return (f"the traced episodes of task {task!r} in {where} hold no motor-LSTM states: their policies "
            f"({', '.join(policies)}) are not MSARNN models")


def read_trace(path: Path, key: str) -> np.ndarray | None:
    """One (T, H) array of a trace file (studies.rollout), float64; None when the file has no `key`.
    A missing, truncated or malformed file is a ReportError naming it."""
    import zipfile
    import zlib

    from studies.report import ReportError

    try:
        with np.load(path, allow_pickle=False) as z:
            if key not in z.files:
                return None
            a = z[key]
    except FileNotFoundError:
        raise ReportError(f"{path}: trace file not found (written by `msarnn sweep --traces`)") from None
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, KeyError) as e:
        raise ReportError(f"{path}: unreadable or truncated trace file ({type(e).__name__}: {e})") from None
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1 or a.dtype.kind not in "fiu":
        raise ReportError(f"{path}: {key!r} must be a (T, H) array of numbers, got {a.shape} {a.dtype}")
    a = a.astype(np.float64)
    if not np.all(np.isfinite(a)):
        raise ReportError(f"{path}: {key!r} holds NaN or inf values")
    return a


def motor_state_pca(episodes: list[EpisodeTrace], window: int = 50) -> PCAResult:
    """PCA of all h_motor states of `episodes` (2 components) and the offset-encoding figures."""
    if not episodes:
        raise ValueError("no episodes with a motor-LSTM trace")
    allh = np.concatenate([e.h_motor for e in episodes], axis=0)   # (ΣT, H)
    mean = allh.mean(axis=0)
    _, s, vt = np.linalg.svd(allh - mean, full_matrices=False)
    comps = vt[:2]                                                  # (2, H)
    explained = (s[:2] ** 2) / float((s ** 2).sum())
    coords = [(e.h_motor - mean) @ comps.T for e in episodes]
    feats = np.stack([c[:window].mean(axis=0) for c in coords])     # (E, 2)
    offs = np.array([e.lateral_offset for e in episodes])
    taught = np.array([e.start_kind == "taught" for e in episodes])
    X = np.c_[feats, np.ones(len(feats))]
    w, *_ = np.linalg.lstsq(X[taught], offs[taught], rcond=None)
    pred = X @ w
    ss_res = float(((pred[taught] - offs[taught]) ** 2).sum())
    ss_tot = float(((offs[taught] - offs[taught].mean()) ** 2).sum())
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else float("nan")
    unseen_mae = float(np.abs(pred[~taught] - offs[~taught]).mean()) if (~taught).any() else None
    span = float(offs[taught].max() - offs[taught].min()) if taught.any() else None
    return PCAResult(list(episodes), coords, explained, r2, unseen_mae, span)


def plot_pca(results: dict[str, PCAResult], path: str | Path, title: str = "") -> None:
    """One panel per policy: PC1/PC2 trajectories coloured by lateral offset (dashed: unseen
    starts), black dots at the first step."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(results)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n + 1.0, 4.0), squeeze=False, layout="constrained")
    offs = [e.lateral_offset for r in results.values() for e in r.episodes]
    norm = matplotlib.colors.Normalize(vmin=min(offs), vmax=max(offs))
    cmap = matplotlib.colormaps["coolwarm"]
    for ax, (name, r) in zip(axes[0], results.items()):
        for e, c in zip(r.episodes, r.coords):
            ax.plot(c[:, 0], c[:, 1], ls="--" if e.start_kind == "unseen" else "-", lw=1.0,
                    color=cmap(norm(e.lateral_offset)), alpha=0.85)
            ax.plot(c[0, 0], c[0, 1], "k.", ms=5)
        mae = "–" if r.unseen_mae_m is None else f"{100 * r.unseen_mae_m:.1f} cm"
        ax.set_title(f"{name}: R² {r.r2_taught:.2f}, unseen err {mae}", fontsize=9)
        ax.set_xlabel(f"PC1 ({100 * r.explained[0]:.0f} %)")
        ax.set_ylabel(f"PC2 ({100 * r.explained[1]:.0f} %)")
    sm = matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=axes[0].tolist(), label="start lateral offset (m)", shrink=0.8)
    if title:
        fig.suptitle(title, fontsize=10)
    from dataio.atomic import atomic_file

    with atomic_file(path) as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)


def summary_lines(results: dict[str, PCAResult]) -> list[str]:
    """A markdown table of the figures behind the plot."""
    rows = ["| policy | episodes (taught/unseen) | PC1+PC2 variance | R² offset ~ PCs (taught) | unseen offset error |",
            "|---|---|---|---|---|"]
    for name, r in results.items():
        t = sum(e.start_kind == "taught" for e in r.episodes)
        u = len(r.episodes) - t
        mae = "–" if r.unseen_mae_m is None else f"{100 * r.unseen_mae_m:.1f} cm (taught span {100 * r.unseen_span_m:.0f} cm)"
        rows.append(f"| {name} | {t}/{u} | {100 * r.explained.sum():.0f} % | {r.r2_taught:.2f} | {mae} |")
    return rows
