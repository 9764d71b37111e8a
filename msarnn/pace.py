"""The training loop's pacing and its text log line: seconds per step since the last line, the session's wall time.

    pace = Pace(); pace.step() ...; sec = pace.sec_per_step()
    log(log_line(done, total, sec, metrics))     # "step 20/2500 0.55 s/step | loss … L_j … L_p …"
"""
from __future__ import annotations

import time


class Pace:
    """Seconds per step over the steps since the last log line, and the session's wall time."""

    def __init__(self) -> None:
        self.t_run = self.t_window = time.perf_counter()
        self.steps = 0
        self.count = 0

    def step(self) -> None:
        self.steps += 1
        self.count += 1

    def sec_per_step(self) -> float:
        sec = (time.perf_counter() - self.t_window) / max(1, self.steps)
        self.t_window, self.steps = time.perf_counter(), 0
        return sec

    def total(self) -> float:
        return time.perf_counter() - self.t_run

    def elapsed(self) -> str:
        """total() as the loss log writes it."""
        return f"{self.total():.1f}"


def log_line(done: int, steps: int, sec: float, m: dict) -> str:
    return (f"step {done:>6}/{steps} {sec:6.2f} s/step | loss {m['loss']:.4g} L_j {m['joint']:.4g} L_p {m['points']:.3g} "
            + (f"L_k {m['keypoint']:.3g} " if "keypoint" in m else "")
            + (f"L_c {m['chunk']:.3g} " if "chunk" in m else "")
            + (f"L_o {m['object']:.3g} " if "object" in m else "")
            + f"α {m['alpha']:.2g} lr {m['lr']:.2g}")
