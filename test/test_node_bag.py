"""Recorded bags replayed into the node at recorded timing (`reachable-space play`): every
result equals the offline engine's for the same states; a malformed bag never breaks it."""
from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from reachable_space_msgs.msg import ReachablePolytope
from reachable_space_ros.bag.bagio import read_bag
from reachable_space_ros.ros.messages import joint_state_fields, stamp_to_ns
from support.node_harness import (
    REPO,
    NodeProcess,
    RosSide,
    marker_problems,
    offline_engine,
    polytope_arrays,
    polytope_problems,
)

WAIT = 20.0


@pytest.fixture(scope="module")
def graph():
    ros = RosSide("bag_test")
    node = NodeProcess({"diagnostics_period": 0.5})
    try:
        yield ros, node
    finally:
        node.kill()
        ros.close()


def play_for(bag: str, seconds: float, ros: RosSide, node: NodeProcess, results,
             topics: tuple[str, ...] = ("/joint_states",)) -> str:
    """Play `bag` at recorded timing until `seconds` after the first result, then SIGINT it."""
    # the node must be up (its joint_states subscription discovered) before the bag starts
    deadline = time.monotonic() + WAIT
    while not ros.node.get_subscriptions_info_by_topic("/joint_states") or \
            not [i for i in ros.node.get_subscriptions_info_by_topic("/joint_states")
                 if i.node_name == "reachable_space_node"]:
        assert node.proc.poll() is None and time.monotonic() < deadline, node.output()
        time.sleep(0.05)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    player = subprocess.Popen(
        [sys.executable, "-m", "reachable_space_ros.cli.main", "play", str(REPO / "bags" / bag),
         "--wait-for-subscribers", "10", "--topics", *topics],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    try:
        assert results.wait_count(1, WAIT), "no result while playing"
        time.sleep(seconds)
        player.send_signal(signal.SIGINT)
        out, _ = player.communicate(timeout=15)
    finally:
        if player.poll() is None:
            player.kill()
            player.communicate()
    assert player.returncode == 0, out
    time.sleep(0.5)  # last results in flight
    return out


def test_free_motion_bag_results_equal_offline_engine(graph) -> None:
    ros, node = graph
    polys = ros.collector(ReachablePolytope, "/reachable_space/polytope")
    markers = ros.collector(MarkerArray, "/reachable_space/markers")
    play_for("panda_free", 2.5, ros, node, polys)

    # the recorded states, by stamp, read from the bag itself
    by_stamp = {}
    for rec in read_bag(REPO / "bags" / "panda_free", ["/joint_states"]):
        msg = deserialize_message(rec.data, JointState)
        by_stamp[stamp_to_ns(msg.header.stamp)] = msg
    results = polys.messages
    # one result per computed state, newest-only: at 100 Hz nearly all states are computed
    stamps = [stamp_to_ns(m.header.stamp) for m in results]
    assert len(stamps) == len(set(stamps)) and stamps == sorted(stamps)
    assert set(stamps) <= set(by_stamp)
    # played ~2.5 s of 100 Hz: most of those ~250 states are computed (newest-only may drop some)
    assert len(stamps) >= 100, len(stamps)
    span = (stamps[-1] - stamps[0]) * 1e-9
    assert len(stamps) >= 0.5 * 100 * span, (len(stamps), span)
    # the offline engine, fed the states the node computed in the same order, agrees exactly
    engine = offline_engine({"diagnostics_period": 0.5})
    for msg in results:
        names, pos, vel, stamp = joint_state_fields(by_stamp[stamp_to_ns(msg.header.stamp)])
        expected = engine.process(names, pos, vel, stamp)
        assert expected is not None
        v, t, n, d = polytope_arrays(msg)
        np.testing.assert_allclose(v, expected.ee.vertices, atol=1e-12)
        np.testing.assert_allclose(d, expected.ee.offsets, atol=1e-12)
        assert msg.volume == pytest.approx(expected.ee.volume, rel=1e-12)
        assert msg.status == int(expected.ee.status)
    assert all(not polytope_problems(m) for m in results[:: max(1, len(results) // 20)])
    assert all(not marker_problems(m) for arr in markers.messages[-5:] for m in arr.markers)


def test_malformed_bag_never_breaks_the_node(graph) -> None:
    ros, node = graph
    polys = ros.collector(ReachablePolytope, "/reachable_space/polytope")
    markers = ros.collector(MarkerArray, "/reachable_space/markers")
    diag = ros.collector(DiagnosticArray, "/diagnostics")
    play_for("panda_malformed", 1.5, ros, node, polys, ("/joint_states", "/environment_planes"))
    assert node.proc.poll() is None, node.output()
    assert len(polys.messages) > 20
    for m in polys.messages:
        assert "non-finite number" not in polytope_problems(m)
    for arr in markers.messages:
        for mk in arr.markers:
            assert all(math.isfinite(c) for p in mk.points for c in (p.x, p.y, p.z))
    assert diag.wait_count(1, 5.0)
    vals = {kv.key: kv.value for kv in diag.messages[-1].status[0].values}
    rejected = {k: int(v) for k, v in vals.items() if k.startswith("total rejected")}
    assert sum(rejected.values()) >= 5, vals
    out = node.output()
    assert "joint state ignored" in out and "Traceback" not in out
    assert node.stop(signal.SIGINT) == 0, out[-3000:]
