"""app/tick_policy.py: newest-state-only ticking and its drop counts."""
from __future__ import annotations

import pytest

from reachable_space_ros.app.tick_policy import TickPolicy


def test_rate_zero_takes_only_the_newest_and_counts_drops() -> None:
    p = TickPolicy(0.0)
    assert p.take(0.0) is None
    p.offer(1)
    assert p.take(0.0) == 1 and p.take(0.0) is None
    for i in range(2, 7):  # five states arrive while "computing"
        p.offer(i)
    assert p.take(1.0) == 6
    assert (p.offered, p.taken, p.dropped) == (6, 2, 4)


def test_rate_ticks_on_a_grid_with_the_newest_since_last_tick() -> None:
    p = TickPolicy(8.0)  # period 0.125 s; times are exact binary fractions
    taken = []
    t = 0.0
    for k in range(128):  # input at 128 Hz for 1 s
        t = k / 128
        p.offer(k)
        item = p.take(t)
        if item is not None:
            taken.append(item)
    assert taken == [0, 16, 32, 48, 64, 80, 96, 112]
    assert p.dropped == 128 - 8 - 1       # all but the taken ones and the one still pending
    assert p.take(t + 0.5) == 127         # the pending one is taken at the next tick


def test_rate_idle_ticks_and_late_consumer_restarts_grid() -> None:
    p = TickPolicy(100.0)
    assert p.take(0.0) is None and p.idle_ticks == 1
    p.offer("a")
    assert p.take(0.005) is None           # not due yet
    assert p.take(0.010) == "a"
    p.offer("b")
    assert p.take(5.0) == "b"              # very late: no burst of catch-up ticks afterwards
    p.offer("c")
    assert p.take(5.001) is None and p.take(5.010) == "c"


def test_negative_rate_is_refused() -> None:
    with pytest.raises(ValueError, match="rate"):
        TickPolicy(-1.0)
