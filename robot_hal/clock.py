"""The clocks the control loop and the robot server read, injectable so their timing logic is tested exactly.

    clock = SYSTEM_CLOCK                 # time.monotonic / time.perf_counter / time.sleep
    run_episode(robot, policy, 150, realtime=True, clock=clock)
    RobotServer(backend, clock=clock)

A clock has `monotonic()` [s] (deadlines, watchdogs), `perf_counter()` [s] (latencies) and
`sleep(s)`. Tests pass a manual clock (tests/robot_hal/fake_clock.py) whose time moves only when the
code sleeps or the test advances it, so pacing, overruns and watchdog deadlines are asserted to the
tick, independent of how loaded the machine is; what the wall clock achieves is a benchmark
(benchmarks/bench_loop_timing.py).
"""
from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    def monotonic(self) -> float: ...

    def perf_counter(self) -> float: ...

    def sleep(self, seconds: float) -> None: ...


class SystemClock:
    """The process's clocks (time.monotonic, time.perf_counter, time.sleep)."""

    monotonic = staticmethod(time.monotonic)
    perf_counter = staticmethod(time.perf_counter)
    sleep = staticmethod(time.sleep)


SYSTEM_CLOCK = SystemClock()
