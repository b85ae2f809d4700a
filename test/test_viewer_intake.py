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


def _poll_view_until(view, condition, timeout: float = 20.0) -> bool:
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        view.poll(0.05)
    return condition()


def test_view_takes_forwarded_only_topics_while_a_client_subscribes() -> None:
    """The polytope array and the diagnostics (viewer/bridge.py's on_demand_topics): a DDS
    subscription of the view only while a WebSocket client subscribes to their channel."""
    import json
    from pathlib import Path

    from websockets.sync.client import connect

    from reachable_space_ros.app.config import NodeConfig
    from reachable_space_ros.viewer.bridge import LiveView

    assert os.environ.get("ROS_DOMAIN_ID"), "set ROS_DOMAIN_ID"
    params = Path(__file__).resolve().parents[1] / "config" / "panda.yaml"
    view = LiveView(NodeConfig.from_yaml(params), port=0)
    try:
        with ros_session("test_viewer_on_demand") as session:
            view.attach(session.node)
            assert view.intake is not None
            array, diagnostics = view.on_demand
            assert array.endswith("/reachable_space/polytopes") and diagnostics == "/diagnostics"

            def taken() -> set[str]:
                assert view.intake is not None
                return {t for t, _ in view.intake.subscriptions}

            def graph(topic: str) -> bool:  # the DDS graph sees the view's reader
                return any(i.node_name == "test_viewer_on_demand"
                           for i in session.node.get_subscriptions_info_by_topic(topic))

            always = set(view.topics) - {array, diagnostics}
            view.poll(0.0)
            assert taken() == always and not graph(array) and not graph(diagnostics)
            with connect(f"ws://127.0.0.1:{view.port}", subprotocols=["foxglove.sdk.v1"]) as ws:
                channels: dict[str, int] = {}
                while array not in channels:
                    msg = json.loads(ws.recv(timeout=10))
                    if msg["op"] == "advertise":
                        channels.update({c["topic"]: c["id"] for c in msg["channels"]})
                ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                    {"id": 7, "channelId": channels[array]}]}))
                assert _poll_view_until(view, lambda: array in taken() and graph(array))
                assert diagnostics not in taken()
                ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": [7]}))
                assert _poll_view_until(view, lambda: array not in taken())
                ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                    {"id": 8, "channelId": channels[diagnostics]}]}))
                assert _poll_view_until(view, lambda: diagnostics in taken())
            # the client gone: no subscription left but the view's own
            assert _poll_view_until(view, lambda: taken() == always)
            assert _poll_view_until(view, lambda: not graph(array) and not graph(diagnostics))
    finally:
        view.close()
