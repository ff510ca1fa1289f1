"""Loop timing: a rate keeper that sleeps to the next frame and measures its own lag."""

from __future__ import annotations

import time
from collections import deque

import numpy as np


class RateKeeper:
    """Keeps a loop at `period_s` on the monotonic clock; records lag (wake-up lateness)."""

    def __init__(self, period_s: float, window: int = 1000) -> None:
        self.period_ns = int(period_s * 1e9)
        self.next_ns = time.monotonic_ns() + self.period_ns
        self.lags_ms: deque[float] = deque(maxlen=window)
        self.periods_ms: deque[float] = deque(maxlen=window)
        self.loops = 0
        self.overruns = 0
        self._last_wake: int | None = None

    def keep_time(self) -> float:
        """Sleep until the next frame. Returns the lag of this wake-up in ms."""
        now = time.monotonic_ns()
        remaining = self.next_ns - now
        if remaining > 0:
            time.sleep(remaining / 1e9)
        wake = time.monotonic_ns()
        lag_ms = (wake - self.next_ns) / 1e6
        if self._last_wake is not None:
            self.periods_ms.append((wake - self._last_wake) / 1e6)
        self._last_wake = wake
        self.lags_ms.append(lag_ms)
        self.loops += 1
        self.next_ns += self.period_ns
        if wake - self.next_ns > self.period_ns:  # fell more than a frame behind: resync
            self.overruns += 1
            self.next_ns = wake + self.period_ns
        return lag_ms

    def stats(self) -> dict[str, float]:
        lags = np.asarray(self.lags_ms) if self.lags_ms else np.zeros(1)
        per = np.asarray(self.periods_ms) if self.periods_ms else np.zeros(1)
        nominal = self.period_ns / 1e6
        jitter = np.abs(per - nominal)
        return {
            "lag_p50_ms": float(max(0.0, np.percentile(lags, 50))),
            "lag_p99_ms": float(max(0.0, np.percentile(lags, 99))),
            "lag_max_ms": float(max(0.0, lags.max())),
            "jitter_p99_ms": float(np.percentile(jitter, 99)),
            "loops": float(self.loops),
            "overruns": float(self.overruns),
        }
