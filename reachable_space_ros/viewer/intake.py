"""``RawIntake``: the live view's DDS subscriptions, taken as bytes from one wait set.

rclpy's executor costs the view more than everything it does with a message: each
``spin_once`` builds a wait set of every entity of the node, a timeout timer, and calls back once
per message (~300 callbacks a second: polytopes, polytope arrays, joint states). The view needs
none of that: it only forwards bytes and reads a few fields. So ``RawIntake`` keeps its
subscriptions (``raw=True``: serialized CDR, no Python message objects) in one rcl wait set of
its own, as rclpy's ``wait_for_message`` does, and ``poll`` wakes at most once per
``period_s``: it waits until a message is ready (or the timeout), then takes every message
waiting on every subscription. Their histories (the QoS depth: 50, 0.5 s of the node's 100 Hz
outputs) hold what arrives between two polls, even when the machine's load holds an idle-priority
view back for a while.

The node's executor must not spin these subscriptions too (the view's loop calls ``poll``
instead of ``spin_once``); their callbacks are never called. ``subscribe`` / ``unsubscribe``
add and drop a topic while the intake lives (the view subscribes to a topic it only forwards
while a client wants it: a reader fewer for the graph's writers otherwise).
"""
from __future__ import annotations

import time
from collections.abc import Mapping
from contextlib import ExitStack
from typing import Any

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

INTAKE_PERIOD_S = 0.02  # at most 50 wake-ups a second (the /tf rate; the display's is 25 Hz)


def _never_called(_: Any) -> None:  # pragma: no cover - the executor never spins these
    raise AssertionError("RawIntake's subscriptions are taken by poll(), not spun")


class RawIntake:
    """Raw subscriptions to ``topics`` (topic -> (message class, QoS profile)) on ``node``."""

    def __init__(self, node: Any, topics: Mapping[str, tuple[type, Any]],
                 period_s: float = INTAKE_PERIOD_S) -> None:
        self.node = node
        self.period_s = period_s
        self.subscriptions: list[tuple[str, Any]] = []
        self._handles: dict[str, ExitStack] = {}  # each rcl handle stays in use while taken
        self._context = ExitStack()
        self._context.enter_context(node.context.handle)
        self._wait_set: Any = None
        for topic, (msgtype, profile) in topics.items():
            self.subscribe(topic, msgtype, profile)
        self._last_wake = -float("inf")

    def subscribe(self, topic: str, msgtype: type, profile: Any) -> None:
        """Take ``topic`` too (after the others in ``poll``'s order); already taken: nothing."""
        if topic in self._handles:
            return
        sub = self.node.create_subscription(msgtype, topic, _never_called, profile, raw=True)
        self.subscriptions.append((topic, sub))
        self._handles[topic] = handles = ExitStack()
        handles.enter_context(sub.handle)
        self._drop_wait_set()  # sized for the subscriptions: made again at the next poll

    def unsubscribe(self, topic: str) -> None:
        """Stop taking ``topic`` (and destroy its subscription); not taken: nothing."""
        if (handles := self._handles.pop(topic, None)) is None:
            return
        handles.close()
        sub = next(s for t, s in self.subscriptions if t == topic)
        self.subscriptions = [(t, s) for t, s in self.subscriptions if t != topic]
        self.node.destroy_subscription(sub)
        self._drop_wait_set()

    def poll(self, timeout_s: float) -> list[tuple[str, bytes, int]]:
        """Every message waiting now, as (topic, CDR bytes, DDS receipt time [ns, system
        clock]), topic by topic in the order of ``topics``, each in arrival order; waits up to
        ``timeout_s`` for the first (at least ``period_s`` after the last wake-up)."""
        pause = self._last_wake + self.period_s - time.monotonic()
        if pause > 0:
            time.sleep(pause)
        if not self.subscriptions:
            time.sleep(max(timeout_s, 0.0))
            self._last_wake = time.monotonic()
            return []
        if self._wait_set is None:
            self._wait_set = _rclpy.WaitSet(len(self.subscriptions), 0, 0, 0, 0, 0,
                                            self.node.context.handle)
        wait_set = self._wait_set
        wait_set.clear_entities()
        for _, sub in self.subscriptions:
            wait_set.add_subscription(sub.handle)
        wait_set.wait(int(max(timeout_s, 0.0) * 1e9))
        self._last_wake = time.monotonic()
        ready = wait_set.get_ready_entities("subscription")
        out: list[tuple[str, bytes, int]] = []
        for topic, sub in self.subscriptions:
            if sub.handle.pointer not in ready:
                continue
            while (taken := sub.handle.take_message(sub.msg_type, True)) is not None:
                out.append((topic, taken[0], taken[1]["received_timestamp"]))
        return out

    def close(self) -> None:
        """Release and destroy the subscriptions."""
        for topic, _ in list(self.subscriptions):
            self.unsubscribe(topic)
        self._context.close()

    def _drop_wait_set(self) -> None:
        if self._wait_set is not None:
            self._wait_set.destroy_when_not_in_use()
            self._wait_set = None
