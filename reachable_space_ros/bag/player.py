"""Publish a rosbag2 bag's messages over DDS at the recorded timing (like `ros2 bag play`).

Messages are published raw (`Publisher.publish(bytes)`: rclpy hands serialized messages to
`publish_raw`), so subscribers receive the recorded bytes unchanged. Each topic's QoS comes from
the bag's `offered_qos_profiles` (see `bagio.playback_qos`): a latched (transient local) planes
topic stays latched. Message k is sent at wall time start + (t_k - t_0) / rate.
"""
from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from reachable_space_ros.ros.session import StopFlag, ros_session

from .bagio import BagError, message_class, playback_qos, read_bag, topics


@dataclass
class PlayResult:
    """Per-topic published counts, the topics skipped (type not installed) and loops done."""

    published: dict[str, int] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)
    loops: int = 0
    interrupted: bool = False

    @property
    def total(self) -> int:
        return sum(self.published.values())


def _wait_matched(executor, publishers: dict, timeout: float, flag: StopFlag) -> None:
    """Wait (up to `timeout`) until every publisher has at least one matched subscription."""
    end = time.monotonic() + timeout
    while time.monotonic() < end and not flag.stop:
        if all(p.get_subscription_count() > 0 for p in publishers.values()):
            return
        executor.spin_once(timeout_sec=0.02)


def _sleep_until(executor, deadline: float, flag: StopFlag) -> None:
    """Sleep until the monotonic `deadline`, servicing the node (graph, acks) meanwhile."""
    while not flag.stop:
        left = deadline - time.monotonic()
        if left <= 0:
            return
        executor.spin_once(timeout_sec=min(left, 0.05))


def play(bag: Path | str, rate: float = 1.0, loop: bool = False,
         topic_names: Sequence[str] | None = None, delay: float = 0.0,
         wait_for_subscribers: float = 0.0, out: TextIO = sys.stderr) -> PlayResult:
    """Play `bag` (MCAP or sqlite3); returns counts. Stops on SIGINT/SIGTERM.

    `delay` [s] waits after creating the publishers (discovery); `wait_for_subscribers` [s] waits
    up to that long for every topic to have a subscriber before the first message.
    """
    from rclpy.duration import Duration

    if not (rate > 0):
        raise BagError(f"rate must be > 0, got {rate}")
    summaries = {t.topic: t for t in topics(bag)}
    wanted = list(summaries) if not topic_names else list(topic_names)
    unknown = [t for t in wanted if t not in summaries]
    if unknown:
        raise BagError(
            f"topics not in {bag}: {', '.join(unknown)} (it has {', '.join(summaries)})"
        )
    result = PlayResult()
    with ros_session("reachable_space_player") as session:
        node, executor, flag = session.node, session.executor, session.flag
        publishers = {}
        for name in wanted:
            summary = summaries[name]
            try:
                cls = message_class(summary.msgtype)
            except BagError as exc:
                result.skipped[name] = str(exc)
                print(f"skipping {name}: {exc}", file=out, flush=True)
                continue
            publishers[name] = node.create_publisher(cls, name, playback_qos(summary.qos))
            result.published[name] = 0
        _sleep_until(executor, time.monotonic() + delay, flag)
        if wait_for_subscribers > 0:
            _wait_matched(executor, publishers, wait_for_subscribers, flag)
        while not flag.stop:
            _play_once(executor, bag, publishers, rate, result, flag)
            result.loops += 1
            if not loop:
                break
        for pub in publishers.values():
            pub.wait_for_all_acked(Duration(seconds=2.0))
        result.interrupted = flag.stop
    return result


def _play_once(executor, bag, publishers: dict, rate: float, result: PlayResult,
               flag: StopFlag) -> None:
    """One pass over the bag at the recorded timing scaled by 1 / rate."""
    start_wall = time.monotonic()
    first: int | None = None
    for msg in read_bag(bag, list(publishers)):
        if flag.stop:
            return
        first = msg.timestamp if first is None else first
        _sleep_until(executor, start_wall + (msg.timestamp - first) * 1e-9 / rate, flag)
        if flag.stop:
            return
        publishers[msg.topic].publish(msg.data)
        result.published[msg.topic] += 1
