"""Windowed rates and latency percentiles for the node's diagnostics (pure Python).

API: ``EventWindow(window_s)``: ``add(t, value=0.0)``, ``rate(now)`` [Hz] and
``percentile(p, now)`` of the values of the events within the last ``window_s`` seconds.
Not thread-safe: the node records and reads its windows from its one executor thread.
"""
from __future__ import annotations

from collections import deque

import numpy as np


class EventWindow:
    """Timestamps (and optional values) of the events of the last ``window_s`` seconds."""

    def __init__(self, window_s: float = 1.0, max_events: int = 100_000) -> None:
        if window_s <= 0:
            raise ValueError("window_s must be > 0")
        self.window_s = float(window_s)
        self._events: deque[tuple[float, float]] = deque(maxlen=max_events)
        self.total = 0

    def add(self, t: float, value: float = 0.0) -> None:
        self._events.append((t, value))
        self.total += 1

    def _recent(self, now: float) -> list[tuple[float, float]]:
        start = now - self.window_s
        while self._events and self._events[0][0] < start:
            self._events.popleft()
        return list(self._events)

    def count(self, now: float) -> int:
        return len(self._recent(now))

    def rate(self, now: float) -> float:
        """Events per second over the window ending at ``now``."""
        return len(self._recent(now)) / self.window_s

    def percentile(self, p: float, now: float) -> float | None:
        """``p``-th percentile of the window's values, None when the window is empty."""
        values = [v for _, v in self._recent(now)]
        return float(np.percentile(values, p)) if values else None
