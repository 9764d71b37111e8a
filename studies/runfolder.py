"""Run folders of `msarnn eval | sweep | demo`: what they hold, and never replacing one by accident.

    prepare_run_folder(out, resume=False, overwrite=False)   # FileExistsError if `out` holds a run;
                                                              # InputError for --resume with --overwrite
    remove_run_outputs(out)                                   # only the files a run writes

A run folder holds the files in RUN_OUTPUTS (studies.sweep, studies.report) and, when asked for, videos/*.mp4
and traces/*.npz. Anything else in it (a user's notes) is never touched, not even by --overwrite.
"""
from __future__ import annotations

from pathlib import Path

from dataio.errors import InputError

RUN_OUTPUTS = ("episodes.jsonl", "sweep.json", "report.md", "report.png", "summary.json")
RUN_OUTPUT_GLOBS = ("videos/*.mp4", "traces/*.npz")


def run_outputs(out: str | Path) -> list[Path]:
    """The non-empty run output files now in `out`."""
    out = Path(out)
    found = [out / n for n in RUN_OUTPUTS if (out / n).is_file() and (out / n).stat().st_size > 0]
    for pattern in RUN_OUTPUT_GLOBS:
        found += sorted(p for p in out.glob(pattern) if p.is_file())
    return found


def remove_run_outputs(out: str | Path) -> list[Path]:
    """Remove an earlier run's outputs from `out` (the files above, nothing else); returns them."""
    found = run_outputs(out)
    for p in found:
        p.unlink()
    return found


def prepare_run_folder(out: str | Path, resume: bool, overwrite: bool, option: str = "--out") -> list[Path]:
    """Check `out` before a run starts: a file is refused; an earlier run's outputs need --resume
    (continue it) or --overwrite (remove them first; returned). Raises FileExistsError / NotADirectoryError."""
    out = Path(out)
    if resume and overwrite:
        raise InputError("--resume and --overwrite together: --resume continues the run in "
                         f"{option} {out}, --overwrite replaces its results; pass one of them")
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"{option} {out}: is a file; allowed: a folder (created when missing)")
    if resume or not out.is_dir():
        return []
    found = run_outputs(out)
    if found and not overwrite:
        names = ", ".join(str(p.relative_to(out)) for p in found[:3]) + (", ..." if len(found) > 3 else "")
        raise FileExistsError(f"{option} {out} already holds an earlier run ({names}); pass --resume to continue it, "
                              f"--overwrite to replace its results (other files there are kept), or choose another {option}")
    return remove_run_outputs(out) if found else []
