"""A run folder's loss record: losses.csv (appended, one flushed row at a time) and its losses.png.

    log = CsvLog(run_dir / "losses.csv", FIELDS, start_step)   # on resume, rows after start_step are dropped
    log.add({"step": 10, "split": "train", "loss": 0.3})
    LossLog(run_dir, start_step).plot()                         # MSARNN's three panels

Shared by the MSARNN trainer (msarnn.train) and the baselines' (msarnn.baselines.train), which log
different columns.
"""
from __future__ import annotations

import csv
import io
from pathlib import Path

from dataio.atomic import atomic_write_text
from dataio.jsonl import open_log, repair_cut_line

# MSARNN's columns (the baselines declare their own)
CSV_FIELDS = ["step", "split", "loss", "joint", "motor", "smooth", "points", "keypoint", "chunk", "object", "alpha", "lr", "sec_per_step",
              "elapsed_s"]


class CsvLog:
    """losses.csv with columns `fields`; a row's keys outside them are ignored, missing ones left empty.
    `float_format`: written for float values (None writes them as Python prints them)."""

    def __init__(self, path: Path, fields: list[str], start_step: int, float_format: str | None = None):
        self.path, self.fields, self.float_format = Path(path), list(fields), float_format
        rows = []
        repair_cut_line(self.path)  # a row cut by a kill would be read as a short row (dataio.jsonl)
        if self.path.exists():
            with open(self.path, newline="") as f:
                rows = [r for r in csv.DictReader(f) if r.get("step", "").isdigit() and int(r["step"]) <= start_step]
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=self.fields)
        w.writeheader()
        w.writerows({k: r.get(k, "") for k in self.fields} for r in rows)
        atomic_write_text(self.path, buf.getvalue())

    def add(self, row: dict) -> None:
        fmt = self.float_format
        with open_log(self.path, newline="") as f:
            csv.DictWriter(f, fieldnames=self.fields).writerow(
                {k: (format(v, fmt) if fmt and isinstance(v, float) else v) for k, v in
                 ((k, row.get(k, "")) for k in self.fields)})


class LossLog(CsvLog):
    """MSARNN's losses.csv + losses.png in `run_dir`."""

    def __init__(self, run_dir: Path, start_step: int):
        super().__init__(Path(run_dir) / "losses.csv", CSV_FIELDS, start_step)
        self.csv_path, self.png_path = self.path, Path(run_dir) / "losses.png"

    def plot(self) -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        with open(self.csv_path, newline="") as f:
            rows = list(csv.DictReader(f))
        fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
        for ax, key, title in zip(axes, ("loss", "motor", "points"), ("L = L_j + α·L_p", "MSE(R̂, R) (normalized)", "L_p")):
            for split, style in (("train", "-"), ("val", "o-")):
                pts = [(int(r["step"]), float(r[key])) for r in rows if r["split"] == split and r[key] not in ("", "nan")]
                if pts:
                    ax.plot(*zip(*pts), style, ms=3, label=split)
            ax.set_title(title)
            ax.set_xlabel("step")
            ax.set_yscale("log")
            ax.grid(alpha=0.3)
            ax.legend()
        fig.tight_layout()
        tmp = self.png_path.with_name(self.png_path.name + ".tmp.png")
        fig.savefig(tmp, dpi=90)
        plt.close(fig)
        tmp.replace(self.png_path)
