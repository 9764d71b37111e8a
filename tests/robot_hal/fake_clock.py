"""A manual clock for timing tests (robot_hal.clock): time moves only by `sleep` and `advance`."""
from __future__ import annotations


class FakeClock:
    def __init__(self, start: float = 1024.0) -> None:  # a power of two: binary-fraction steps stay exact
        self.now = float(start)
        self.sleeps: list[float] = []

    def monotonic(self) -> float:
        return self.now

    def perf_counter(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        assert seconds >= 0, f"sleep({seconds})"
        self.sleeps.append(seconds)
        self.now += seconds

    def advance(self, seconds: float) -> None:
        self.now += seconds
