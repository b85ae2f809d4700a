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
instead of ``spin_once``); their callbacks are never called.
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
        self.subscriptions = [
            (topic, node.create_subscription(msgtype, topic, _never_called, profile, raw=True))
            for topic, (msgtype, profile) in topics.items()]
        self._handles = ExitStack()  # the rcl handles stay in use while the intake lives
        for _, sub in self.subscriptions:
            self._handles.enter_context(sub.handle)
        self._handles.enter_context(node.context.handle)
        self._wait_set = _rclpy.WaitSet(len(self.subscriptions), 0, 0, 0, 0, 0,
                                        node.context.handle)
        self._last_wake = -float("inf")

    def poll(self, timeout_s: float) -> list[tuple[str, bytes, int]]:
        """Every message waiting now, as (topic, CDR bytes, DDS receipt time [ns, system
        clock]), topic by topic in the order of ``topics``, each in arrival order; waits up to
        ``timeout_s`` for the first (at least ``period_s`` after the last wake-up)."""
        pause = self._last_wake + self.period_s - time.monotonic()
        if pause > 0:
            time.sleep(pause)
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
        self._handles.close()
        for _, sub in self.subscriptions:
            self.node.destroy_subscription(sub)
        self.subscriptions.clear()
