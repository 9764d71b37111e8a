"""What the wall clock gives the control loop's pacing on this machine (the logic is tested exactly on a
manual clock: tests/robot_hal/test_timing.py).

    .venv/bin/python benchmarks/bench_loop_timing.py                 # 50 Hz, 200 periods, a 5 ms policy
    .venv/bin/python benchmarks/bench_loop_timing.py --rate 10 --periods 100 --busy-ms 30

Runs robot_hal.loop.run_episode(realtime=True) on the in-memory FakeRobot (tests/robot_hal) with a
policy that busy-waits `--busy-ms` per step, and prints the achieved period (mean, p50, p99, max
[ms]), the overruns (count, max [ms]) and the sleep error — figures of the machine and its load,
not pass/fail.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "robot_hal"))

from fake_robot import TEST_HOME, FakeRobot  # noqa: E402

from robot_hal.loop import PolicyAction, run_episode  # noqa: E402


class BusyPolicy:
    def __init__(self, busy_s: float) -> None:
        self.busy_s, self.stamps = busy_s, []

    def reset(self) -> None:
        self.stamps = []

    def step(self, obs) -> PolicyAction:
        self.stamps.append(time.monotonic())
        end = time.perf_counter() + self.busy_s
        while time.perf_counter() < end:
            pass
        return PolicyAction(target=TEST_HOME.copy())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rate", type=float, default=50.0, help="control rate [Hz] (default 50)")
    ap.add_argument("--periods", type=int, default=200)
    ap.add_argument("--busy-ms", type=float, default=5.0, help="policy time per step [ms] (default 5)")
    a = ap.parse_args(argv)
    servo = a.rate * max(1, round(500 / a.rate))
    policy = BusyPolicy(a.busy_ms / 1e3)
    log = run_episode(FakeRobot(control_rate_hz=a.rate, servo_rate_hz=servo), policy, a.periods, realtime=True)
    periods = np.diff(policy.stamps) * 1e3
    over = np.array([r.overrun_s for r in log.steps]) * 1e3
    target = 1e3 / a.rate
    print(f"rate {a.rate:g} Hz (period {target:.2f} ms), {a.periods} periods, policy {a.busy_ms:g} ms per step")
    print(f"achieved period [ms]: mean {periods.mean():.3f}  p50 {np.median(periods):.3f}  "
          f"p99 {np.percentile(periods, 99):.3f}  max {periods.max():.3f}  (|error| p99 "
          f"{np.percentile(np.abs(periods - target), 99):.3f})")
    print(f"overruns: {log.n_overruns} of {a.periods}, max {over.max():.3f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
