"""Newest-state-only ticking: compute on the latest joint state, never on a queue of stale ones.

API (pure Python, no rclpy; the node's worker thread and the offline replay both use it):

- ``TickPolicy(rate)``; ``offer(item)`` stores the newest item (the one it replaces, if never
  taken, is counted in ``dropped``); ``take(now) -> item | None`` returns the newest item when a
  tick is due at time ``now`` [s, any monotonic clock]; ``wait(timeout, clock)`` blocks (threads)
  until ``take`` would return something, or the timeout, or ``close()``.
- ``rate == 0``: every offered item is due at once; items offered while the consumer is busy
  overwrite each other, so only the newest one is computed next (the others count as dropped).
- ``rate > 0``: ticks on a fixed grid of period 1/rate; a tick takes the newest item offered since
  the previous tick; a tick with nothing new is ``idle`` (no output). A consumer late by more than
  one period restarts the grid from ``now`` instead of bursting to catch up.

Counters: ``offered``, ``taken``, ``dropped``, ``idle_ticks`` (``stats()`` returns them).
"""
from __future__ import annotations

import threading
import time
from typing import Any, Callable, Generic, TypeVar

T = TypeVar("T")


class TickPolicy(Generic[T]):
    """Holds at most one pending item and decides when it is due (see module docstring)."""

    def __init__(self, rate: float = 0.0) -> None:
        self._cond = threading.Condition()
        self._pending: T | None = None
        self._has_pending = False
        self._next_due: float | None = None
        self._closed = False
        self.rate = 0.0
        self.offered = 0
        self.taken = 0
        self.dropped = 0
        self.idle_ticks = 0
        self.set_rate(rate)

    # ------------------------------------------------------------------ configuration
    def set_rate(self, rate: float) -> None:
        """Change the rate [Hz] (0 = on every new item); the grid restarts at the next take."""
        if not rate >= 0.0:
            raise ValueError(f"rate must be >= 0, got {rate}")
        with self._cond:
            self.rate = float(rate)
            self._next_due = None
            self._cond.notify_all()

    @property
    def period(self) -> float:
        return 1.0 / self.rate if self.rate > 0 else 0.0

    # ------------------------------------------------------------------ producer side
    def offer(self, item: T) -> None:
        """Store ``item`` as the newest; an untaken previous item is dropped."""
        with self._cond:
            if self._has_pending:
                self.dropped += 1
            self._pending, self._has_pending = item, True
            self.offered += 1
            if self.rate <= 0:  # at a fixed rate the waiter sleeps until the tick: no wake-ups
                self._cond.notify_all()

    def close(self) -> None:
        """Wake every waiter for good (shutdown)."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    @property
    def closed(self) -> bool:
        return self._closed

    # ------------------------------------------------------------------ consumer side
    def time_to_due(self, now: float) -> float:
        """Seconds until the next tick (0 when due; rate 0: always 0)."""
        with self._cond:
            return self._time_to_due(now)

    def _time_to_due(self, now: float) -> float:
        if self.rate <= 0 or self._next_due is None:
            return 0.0
        return max(0.0, self._next_due - now)

    def take(self, now: float) -> T | None:
        """The newest item if a tick is due at ``now``, else None (see module docstring)."""
        with self._cond:
            return self._take(now)

    def _take(self, now: float) -> T | None:
        if self.rate > 0:
            if self._next_due is not None and now < self._next_due:
                return None
            self._advance_grid(now)
            if not self._has_pending:
                self.idle_ticks += 1
                return None
        elif not self._has_pending:
            return None
        item, self._pending, self._has_pending = self._pending, None, False
        self.taken += 1
        return item

    def _advance_grid(self, now: float) -> None:
        period = self.period
        if self._next_due is None or now - self._next_due > period:
            self._next_due = now + period  # first tick, or too late: restart the grid
        else:
            self._next_due += period

    def wait(self, timeout: float, clock: Callable[[], float] = time.monotonic) -> T | None:
        """Block until an item is due (returned), ``timeout`` seconds pass or ``close()``."""
        deadline = clock() + timeout
        with self._cond:
            while not self._closed:
                now = clock()
                if self.rate > 0:
                    delay = self._time_to_due(now)
                    if delay <= 0.0:
                        item = self._take(now)
                        if item is not None:
                            return item
                        continue  # idle tick: the grid moved on
                elif self._has_pending:
                    return self._take(now)
                else:
                    delay = deadline - now
                remaining = deadline - now
                if remaining <= 0.0:
                    return None
                self._cond.wait(min(delay if delay > 0 else remaining, remaining))
            return None

    def stats(self) -> dict[str, Any]:
        with self._cond:
            return {"offered": self.offered, "taken": self.taken, "dropped": self.dropped,
                    "idle_ticks": self.idle_ticks, "rate": self.rate}
