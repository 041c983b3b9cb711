"""Clocks are injected, never read from module globals: the SITL and the companion take a Clock,
so tests and benchmarks can substitute their own."""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    def monotonic(self) -> float:
        """Seconds on a monotonic clock (wall time, for pacing and timeouts)."""
        ...

    def unix(self) -> float:
        """Seconds since the Unix epoch (for tlog timestamps)."""
        ...


class SystemClock:
    def monotonic(self) -> float:
        return time.monotonic()

    def unix(self) -> float:
        return time.time()
