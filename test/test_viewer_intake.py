"""viewer/intake.py: raw messages taken from the view's own wait set, over real DDS."""
from __future__ import annotations

import os
import time

from std_msgs.msg import String, UInt32

from reachable_space_ros.ros import qos
from reachable_space_ros.ros.session import ros_session
from reachable_space_ros.viewer.intake import RawIntake


def _poll_until(intake: RawIntake, count: int, timeout: float = 20.0) -> list[list]:
    """The non-empty batches of ``poll`` until ``count`` messages in all."""
    batches: list[list] = []
    deadline = time.monotonic() + timeout
    while sum(map(len, batches)) < count and time.monotonic() < deadline:
        if batch := intake.poll(0.05):
            batches.append(batch)
    return batches


def test_intake_takes_every_message_as_bytes_in_order() -> None:
    assert os.environ.get("ROS_DOMAIN_ID"), "set ROS_DOMAIN_ID"
    with ros_session("test_viewer_intake") as session:
        node = session.node
        first = node.create_publisher(UInt32, "/test_intake/first", qos.OUTPUT)
        second = node.create_publisher(String, "/test_intake/second", qos.OUTPUT)
        intake = RawIntake(node, {"/test_intake/first": (UInt32, qos.VIEW),
                                  "/test_intake/second": (String, qos.VIEW)}, period_s=0.05)
        try:
            deadline = time.monotonic() + 20.0
            while (first.get_subscription_count() < 1 or second.get_subscription_count() < 1
                   ) and time.monotonic() < deadline:
                time.sleep(0.05)
            assert intake.poll(0.0) == []          # nothing published yet
            sent_ns = time.time_ns()
            for i in range(4):                     # within the history depth of each
                second.publish(String(data=f"m{i}"))
                first.publish(UInt32(data=i))
            batches = _poll_until(intake, 8)
            got = [m for batch in batches for m in batch]
            # each topic in publication order, as CDR bytes
            assert [bytes(d) for t, d, _ in got if t == "/test_intake/first"] == [
                b"\x00\x01\x00\x00" + i.to_bytes(4, "little") for i in range(4)]
            assert [bytes(d) for t, d, _ in got if t == "/test_intake/second"] == [
                b"\x00\x01\x00\x00\x03\x00\x00\x00m%d\x00" % i for i in range(4)]
            for batch in batches:  # within a poll: topic by topic in the order given
                topics = [t for t, _, _ in batch]
                assert topics == sorted(topics, key=["/test_intake/first",
                                                     "/test_intake/second"].index)
            assert all(sent_ns <= r <= time.time_ns() for _, _, r in got)  # DDS receipt times
            # at most one wake-up per period: a poll right after one waits out the period
            start = time.monotonic()
            intake.poll(0.0)
            assert time.monotonic() - start >= 0.04
        finally:
            intake.close()
        assert intake.subscriptions == []
        assert node.get_subscriptions_info_by_topic("/test_intake/first") == []
