"""Several robots: two node instances in namespaces, one built from robot_description with a
frame_prefix, latched planes published before it started; both stop cleanly on SIGTERM."""
from __future__ import annotations

import signal
import time
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from shape_msgs.msg import Plane
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from reachable_space_msgs.msg import EnvironmentPlanes, ReachablePolytope
from reachable_space_ros.core.robot_model import panda_urdf_path
from reachable_space_ros.ros import qos
from reachable_space_ros.ros.messages import joint_state_msg
from support.node_harness import (
    PANDA_JOINTS,
    Q_HOME,
    NodeProcess,
    RosSide,
    marker_problems,
    polytope_arrays,
    polytope_problems,
)

WAIT = 20.0
Z_TABLE = 0.5  # plane z <= 0.5: cuts the polytope (z in [0.34, 0.77] at Q_HOME, tcp z = 0.56)


@pytest.fixture(scope="module")
def graph():
    ros = RosSide("namespaced_test")
    nodes = []
    try:
        # published BEFORE the node starts: transient local must deliver them
        desc = ros.publisher(String, "/r2/robot_description", qos.ROBOT_DESCRIPTION)
        desc.publish(String(data=Path(panda_urdf_path()).read_text()))
        planes = ros.publisher(EnvironmentPlanes, "/r2/environment_planes",
                               qos.ENVIRONMENT_PLANES)
        msg = EnvironmentPlanes()
        msg.header.frame_id = "r2/panda_link0"
        msg.planes = [Plane(coef=[0.0, 0.0, 1.0, -Z_TABLE])]
        planes.publish(msg)
        time.sleep(0.2)
        nodes.append(NodeProcess({"robot.use_robot_description": True, "frame_prefix": "r2/"},
                                 namespace="/r2"))
        nodes.append(NodeProcess({}, namespace="/r3"))
        yield ros, nodes
    finally:
        for n in nodes:
            n.kill()
        ros.close()


def _answer(ros, pub, coll, proc, accept=lambda m: True) -> ReachablePolytope:
    """Send states until the node gives an answer that `accept`s (discovery, model loading and
    the delivery of latched messages take a moment)."""
    ros.wait_matched(pub, WAIT, proc)
    deadline = time.monotonic() + WAIT
    stamp = time.time_ns()
    while not any(accept(m) for m in coll.messages):
        assert time.monotonic() < deadline, f"{[m.status for m in coll.messages]}\n" \
            f"{proc.output()}"
        stamp += 10_000_000
        pub.publish(joint_state_msg(PANDA_JOINTS, Q_HOME, [0.0] * 7, stamp))
        coll.wait_count(len(coll.messages) + 1, 0.2)
    return next(m for m in coll.messages if accept(m))


def _below_table(m: ReachablePolytope) -> bool:
    v, *_ = polytope_arrays(m)
    return len(v) > 0 and v[:, 2].max() <= Z_TABLE + 1e-7


def test_two_namespaced_instances_with_prefix_description_and_latched_planes(graph) -> None:
    ros, (r2, r3) = graph
    out2 = ros.collector(ReachablePolytope, "/r2/reachable_space/polytope")
    out3 = ros.collector(ReachablePolytope, "/r3/reachable_space/polytope")
    markers2 = ros.collector(MarkerArray, "/r2/reachable_space/markers")
    diag = ros.collector(DiagnosticArray, "/diagnostics")
    js2 = ros.publisher(JointState, "/r2/joint_states")
    js3 = ros.publisher(JointState, "/r3/joint_states")

    # the latched plane (published before the node existed) applies without being re-sent
    p2 = _answer(ros, js2, out2, r2, _below_table)
    assert not out3.messages, "r3 answered joint states of r2"
    assert p2.header.frame_id == "r2/panda_link0"
    assert p2.status == ReachablePolytope.STATUS_OK and polytope_problems(p2) == []
    assert markers2.wait_count(1, WAIT)
    for m in markers2.messages[0].markers:
        assert m.header.frame_id == "r2/panda_link0" and not marker_problems(m)

    p3 = _answer(ros, js3, out3, r3)
    assert p3.header.frame_id == "panda_link0"
    v3, *_ = polytope_arrays(p3)
    assert v3[:, 2].max() > Z_TABLE + 0.01  # no planes on r3: its polytope is not cut
    assert p3.volume > p2.volume
    np.testing.assert_allclose([p3.current_position.x, p3.current_position.z],
                               [p2.current_position.x, p2.current_position.z], atol=1e-12)

    wanted = {("reachable_space_node", "/r2"), ("reachable_space_node", "/r3")}
    deadline = time.monotonic() + 10.0  # the graph cache fills in asynchronously
    while not wanted <= set(ros.node.get_node_names_and_namespaces()):
        assert time.monotonic() < deadline, ros.node.get_node_names_and_namespaces()
        time.sleep(0.1)
    assert diag.wait_for(lambda ms: {m.status[0].name for m in ms} >= {
        "r2/reachable_space_node: reachable space", "r3/reachable_space_node: reachable space"},
        5.0)


def test_sigterm_shuts_both_down_cleanly(graph) -> None:
    _, nodes = graph
    for n in nodes:
        n.proc.send_signal(signal.SIGTERM)
    for n in nodes:
        code = n.stop(signal.SIGTERM)
        out = n.output()
        assert code == 0, out[-3000:]
        assert "Traceback" not in out, out[-3000:]
