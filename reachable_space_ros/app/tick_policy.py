"""Newest-state-only ticking: compute on the latest joint state, never on a queue of stale ones.

API (pure Python, no rclpy; the node and the offline replay both use it, each from one thread):

- ``TickPolicy(rate)``; ``offer(item)`` stores the newest item (the one it replaces, if never
  taken, is counted in ``dropped``); ``take(now) -> item | None`` returns the newest item when a
  tick is due at time ``now`` [s, any monotonic clock].
- ``rate == 0``: every offered item is due at once; items offered while the consumer is busy
  overwrite each other, so only the newest one is computed next (the others count as dropped).
  The node uses this mode and drives ``rate > 0`` with a ROS timer (its own grid).
- ``rate > 0``: ticks on a fixed grid of period 1/rate; a tick takes the newest item offered since
  the previous tick; a tick with nothing new is ``idle`` (no output). A consumer late by more than
  one period restarts the grid from ``now`` instead of bursting to catch up. The offline replay,
  which has no timer, ticks this way on the recorded receipt times.

Counters (attributes): ``offered``, ``taken``, ``dropped``, ``idle_ticks``.
"""
from __future__ import annotations

from typing import Generic, TypeVar

T = TypeVar("T")


class TickPolicy(Generic[T]):
    """Holds at most one pending item and decides when it is due (see module docstring)."""

    def __init__(self, rate: float = 0.0) -> None:
        if not rate >= 0.0:
            raise ValueError(f"rate must be >= 0, got {rate}")
        self.rate = float(rate)
        self._pending: T | None = None
        self._has_pending = False
        self._next_due: float | None = None
        self.offered = 0
        self.taken = 0
        self.dropped = 0
        self.idle_ticks = 0

    @property
    def period(self) -> float:
        return 1.0 / self.rate if self.rate > 0 else 0.0

    def offer(self, item: T) -> None:
        """Store ``item`` as the newest; an untaken previous item is dropped."""
        if self._has_pending:
            self.dropped += 1
        self._pending, self._has_pending = item, True
        self.offered += 1

    def take(self, now: float) -> T | None:
        """The newest item if a tick is due at ``now``, else None (see module docstring)."""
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
