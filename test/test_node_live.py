"""The live node over real DDS: outputs, rviz2-valid markers, bad input, planes, parameters,
rate policy, diagnostics and a clean SIGINT shutdown. One node process for the module."""
from __future__ import annotations

import csv
import math
import os
import signal
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
from shape_msgs.msg import Plane
from visualization_msgs.msg import Marker, MarkerArray

from reachable_space_msgs.msg import EnvironmentPlanes, ReachablePolytope, ReachablePolytopeArray
from reachable_space_ros.core.reachable_space import ReachableSpaceComputer, ReachableSpaceOptions
from reachable_space_ros.core.robot_model import RobotModel
from reachable_space_ros.ros import qos
from reachable_space_ros.ros.messages import joint_state_msg, stamp_to_ns
from reachable_space_ros.ros.node import TRACE_COLUMNS, TRACE_ENV
from support.node_harness import (
    PANDA_JOINTS,
    Q_HOME,
    NodeProcess,
    RosSide,
    marker_problems,
    offline_engine,
    polytope_arrays,
    polytope_problems,
)

PARAMS = {"envelope_links": ["panda_link5"], "cube.publish": True,
          "markers.show_vertices": True, "diagnostics_period": 0.5, "warning_throttle": 0.0}
WAIT = 20.0


class Live:
    """The node under test and the test's side of the graph."""

    def __init__(self) -> None:
        self.ros = RosSide("live_test")
        self.poly = self.ros.collector(ReachablePolytope, "reachable_space/polytope")
        self.polys = self.ros.collector(ReachablePolytopeArray, "reachable_space/polytopes")
        self.markers = self.ros.collector(MarkerArray, "reachable_space/markers")
        self.diag = self.ros.collector(DiagnosticArray, "/diagnostics")
        self.js = self.ros.publisher(JointState, "joint_states")
        self.planes = self.ros.publisher(EnvironmentPlanes, "environment_planes",
                                         qos.ENVIRONMENT_PLANES)
        self.obstacles = self.ros.publisher(MarkerArray, "environment_obstacles",
                                            qos.ENVIRONMENT_OBSTACLES)
        # the node records its ticks (ros/node.py TRACE_ENV), written when it stops
        self.trace = Path(tempfile.mkdtemp(prefix="rs_trace_")) / "trace.csv"
        os.environ[TRACE_ENV] = str(self.trace)
        try:
            self.node = NodeProcess(PARAMS)
        finally:
            del os.environ[TRACE_ENV]
        self.ros.wait_matched(self.js, WAIT, self.node)
        self.stamp = time.time_ns()
        self.handshake = self._handshake()

    def _handshake(self) -> list[tuple[int, list[float], list[float]]]:
        """Send states until the node answers (discovery is asymmetric: our publisher can see
        its subscription before it sees us); return the states it computed, in order."""
        sent = {}
        deadline = time.monotonic() + WAIT
        while not self.poly.messages:
            assert time.monotonic() < deadline, f"node never answered\n{self.node.output()}"
            stamp = self.send()
            sent[stamp] = (list(Q_HOME), [0.0] * 7)
            self.poly.wait_count(1, 0.2)
        time.sleep(0.5)  # let the answers to the states still in flight arrive
        done = [stamp_to_ns(m.header.stamp) for m in self.poly.messages]
        return [(s, *sent[s]) for s in done]

    def next_stamp(self) -> int:
        self.stamp += 10_000_000
        return self.stamp

    def send(self, q=Q_HOME, dq=None, names=PANDA_JOINTS, stamp=None) -> int:
        stamp = self.next_stamp() if stamp is None else stamp
        dq = [0.0] * len(q) if dq is None else dq
        self.js.publish(joint_state_msg(names, q, dq, stamp))
        return stamp

    def result(self, stamp: int, timeout: float = WAIT) -> ReachablePolytope:
        def found(ms):
            return any(stamp_to_ns(m.header.stamp) == stamp for m in ms)
        assert self.poly.wait_for(found, timeout), \
            f"no polytope for stamp {stamp}\n{self.node.output()[-3000:]}"
        return next(m for m in self.poly.messages if stamp_to_ns(m.header.stamp) == stamp)

    def markers_for(self, stamp: int) -> MarkerArray:
        def found(ms):
            return any(m.markers and stamp_to_ns(m.markers[0].header.stamp) == stamp for m in ms)
        assert self.markers.wait_for(found, WAIT)
        return next(m for m in self.markers.messages
                    if stamp_to_ns(m.markers[0].header.stamp) == stamp)

    def stamps(self) -> set[int]:
        return {stamp_to_ns(m.header.stamp) for m in self.poly.messages}

    def diagnostics_after(self, t: float, predicate, timeout: float = 5.0) -> DiagnosticStatus:
        got = []

        def ok(_):
            for rt, m in list(self.diag.items):
                if rt > t and m.status and predicate(m.status[0]):
                    got.append(m.status[0])
                    return True
            return False
        assert self.diag.wait_for(ok, timeout), [m.status[0].message for m in self.diag.messages
                                                  [-3:]]
        return got[0]

    def close(self) -> None:
        self.node.kill()
        self.ros.close()


@pytest.fixture(scope="module")
def live():
    env = Live()
    try:
        yield env
    finally:
        env.close()


def values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def _states(n: int) -> list[tuple[list[float], list[float]]]:
    rng = np.random.default_rng(3)
    out = []
    for _ in range(n):
        q = np.array(Q_HOME) + rng.uniform(-0.3, 0.3, 7)
        dq = rng.uniform(-0.5, 0.5, 7)
        out.append((q.tolist(), dq.tolist()))
    return out


def test_one_result_per_state_equal_to_the_offline_engine(live) -> None:
    """First test of the module: the node has computed nothing yet, so the offline engine fed
    the same states in the same order must give bit-identical results (same warm starts)."""
    engine = offline_engine(PARAMS)
    # the bare core, with the same history (the engine's warm-up at the neutral pose first)
    core = ReachableSpaceComputer(RobotModel.panda(), ReachableSpaceOptions(time_limit=0.25))
    core.compute(core.robot.neutral(), np.zeros(7))
    for stamp, q, dq in live.handshake:  # what the node computed before: same warm starts
        engine.process(PANDA_JOINTS, q, dq, stamp)
        core.compute(q, dq)
    live.poly.clear()
    states = _states(6)
    for q, dq in states:
        stamp = live.send(q, dq)
        msg = live.result(stamp)
        arr_ok = live.polys.wait_for(
            lambda ms, stamp=stamp: any(stamp_to_ns(m.header.stamp) == stamp for m in ms), WAIT)
        assert arr_ok
        arr = next(m for m in live.polys.messages if stamp_to_ns(m.header.stamp) == stamp)
        expected = engine.process(PANDA_JOINTS, q, dq, stamp)
        bare = core.compute(q, dq)
        np.testing.assert_array_equal(bare.vertices, expected.ee.vertices)
        assert msg.status == ReachablePolytope.STATUS_OK, msg.status_message
        assert msg.header.frame_id == "panda_link0" and msg.frame == "panda_hand_tcp"
        assert msg.kind == ReachablePolytope.KIND_FRAME
        v, t, n, d = polytope_arrays(msg)
        np.testing.assert_allclose(v, expected.ee.vertices, atol=1e-12)
        np.testing.assert_array_equal(t, expected.ee.triangles)
        np.testing.assert_allclose(n, expected.ee.normals, atol=1e-12)
        np.testing.assert_allclose(d, expected.ee.offsets, atol=1e-12)
        assert msg.volume == pytest.approx(expected.ee.volume, rel=1e-12)
        assert msg.lp_count == expected.ee.lp_count and msg.horizon == 0.15
        assert polytope_problems(msg) == []
        # the array: end effector then the panda_link5 box envelope, same stamp and frame
        assert [(p.frame, p.kind) for p in arr.polytopes] == [
            ("panda_hand_tcp", ReachablePolytope.KIND_FRAME),
            ("panda_link5", ReachablePolytope.KIND_LINK_BOX)]
        assert arr.polytopes[0] == msg
        assert arr.polytopes[1].volume == pytest.approx(expected.polytopes[1].volume, rel=1e-12)
        for p in arr.polytopes:
            assert polytope_problems(p) == []
            assert stamp_to_ns(p.header.stamp) == stamp
    # exactly one result per state, no duplicates
    assert len(live.poly.messages) == len(states) == len(live.stamps())


def test_markers_are_valid_for_rviz2_and_stable(live) -> None:
    stamp = live.send()
    arr = live.markers_for(stamp)
    problems = [(m.ns, m.id, marker_problems(m)) for m in arr.markers if marker_problems(m)]
    assert not problems
    by_key = {(m.ns, m.id): m for m in arr.markers}
    assert set(by_key) == {(ns, i) for ns in ("frame/panda_hand_tcp", "box/panda_link5",
                                              "cube/panda_hand_tcp") for i in range(4)}
    for m in arr.markers:
        assert stamp_to_ns(m.header.stamp) == stamp and m.header.frame_id == "panda_link0"
    mesh = by_key[("frame/panda_hand_tcp", 0)]
    assert mesh.type == Marker.TRIANGLE_LIST and mesh.action == Marker.ADD
    assert 0 < mesh.color.a < 1
    assert by_key[("frame/panda_hand_tcp", 1)].type == Marker.LINE_LIST
    assert by_key[("frame/panda_hand_tcp", 2)].type == Marker.SPHERE_LIST
    text = by_key[("frame/panda_hand_tcp", 3)]
    assert text.type == Marker.TEXT_VIEW_FACING and " L" in text.text
    assert by_key[("cube/panda_hand_tcp", 3)].action == Marker.DELETE  # no text on the cube
    # the mesh is the polytope's triangles
    poly = live.result(stamp)
    v, t, _, _ = polytope_arrays(poly)
    pts = np.array([[p.x, p.y, p.z] for p in mesh.points])
    np.testing.assert_allclose(pts, v[t].reshape(-1, 3))
    # the next result reuses the same namespaces and ids (in-place update)
    arr2 = live.markers_for(live.send())
    assert {(m.ns, m.id) for m in arr2.markers} == set(by_key)


def test_bad_joint_states_never_crash_or_output(live) -> None:
    """Every malformed state is dropped with a warning and counted; good ones still work."""
    good = live.send()
    live.result(good)
    nan = float("nan")
    bad_cases = {
        "non_finite": dict(q=[0.0, nan, 0.0, -1.5, 0.0, 1.8, 0.0]),
        "non_finite ": dict(q=Q_HOME, dq=[0.0, 0.0, float("inf"), 0.0, 0.0, 0.0, 0.0]),
        "missing_joints": dict(q=Q_HOME[:6], dq=[0.0] * 6, names=PANDA_JOINTS[:6]),
        "duplicate_names": dict(q=Q_HOME + [0.0], dq=[0.0] * 8,
                                names=PANDA_JOINTS + ["panda_joint3"]),
        "out_of_limits": dict(q=[3.5] + Q_HOME[1:]),
    }
    sent_bad = []
    for _case, kw in bad_cases.items():
        sent_bad.append(live.send(**kw))
        time.sleep(0.02)  # sensor-data QoS keeps the last 5: do not burst
    # mismatched lengths (built by hand: joint_state_msg keeps them consistent)
    msg = joint_state_msg(PANDA_JOINTS, Q_HOME, [0.0] * 7, live.next_stamp())
    msg.position = Q_HOME[:5]
    live.js.publish(msg)
    sent_bad.append(stamp_to_ns(msg.header.stamp))
    time.sleep(0.02)
    # stamp going backwards (older than `good`)
    sent_bad.append(live.send(stamp=good - 5_000_000))  # off the 10 ms grid: unique
    time.sleep(0.02)
    sentinel = live.send()
    live.result(sentinel)
    assert not (set(sent_bad) & live.stamps()), "a rejected state produced a polytope"
    out = live.node.output()
    for reason in ("non-finite", "lacks", "duplicate joint names", "outside", "positions for",
                   "backwards"):
        assert reason in out, f"no warning containing {reason!r}"
    st = live.diagnostics_after(time.monotonic(),
                                lambda s: "total rejected stamp_backwards" in values(s))
    vals = values(st)
    assert int(vals["total rejected non_finite"]) >= 2
    for key in ("missing_joints", "duplicate_names", "out_of_limits", "length_mismatch",
                "stamp_backwards"):
        assert int(vals[f"total rejected {key}"]) >= 1, key
    assert live.node.proc.poll() is None


def test_corrected_states_are_used_with_a_note(live) -> None:
    # extra joints (fingers) ignored, velocities missing -> dq = 0, slightly past a limit -> clamp
    names = PANDA_JOINTS + ["panda_finger_joint1", "panda_finger_joint2"]
    s1 = live.send(q=Q_HOME + [0.02, 0.02], dq=[], names=names)
    m1 = live.result(s1)
    assert m1.status == ReachablePolytope.STATUS_OK and "dq = 0" in m1.status_message
    q = list(Q_HOME)
    q[0] = 2.8973 + 0.01  # 0.01 rad past panda_joint1's limit, margin 0.02
    s2 = live.send(q=q)
    m2 = live.result(s2)
    assert m2.status in (ReachablePolytope.STATUS_OK, ReachablePolytope.STATUS_DEGENERATE)
    assert "clamped position of panda_joint1" in m2.status_message
    assert polytope_problems(m2) == []


def _planes(*coefs, frame="panda_link0") -> EnvironmentPlanes:
    msg = EnvironmentPlanes()
    msg.header.frame_id = frame
    msg.planes = [Plane(coef=[float(c) for c in coef]) for coef in coefs]
    return msg


def test_environment_planes_cut_empty_reject_and_clear(live) -> None:
    free = live.result(live.send())
    z_now = free.current_position.z
    # a table through the current position: c = [0, 0, 1, -z]  <=>  z <= z_now; plus a bad plane
    live.planes.publish(_planes([0, 0, 1, -z_now], [0, 0, 0, 1.0]))
    time.sleep(0.3)
    cut = live.result(live.send())
    v, *_ = polytope_arrays(cut)
    assert cut.status == ReachablePolytope.STATUS_OK
    assert v[:, 2].max() <= z_now + 1e-7 < free.vertices[0].z + 1.0
    assert cut.volume < 0.8 * free.volume
    assert polytope_problems(cut) == []
    assert "zero normal" in live.node.output()
    # planes excluding every reachable point: EMPTY, no geometry, markers deleted
    live.planes.publish(_planes([0, 0, 1, 5.0]))  # z <= -5
    time.sleep(0.3)
    stamp = live.send()
    empty = live.result(stamp)
    assert empty.status == ReachablePolytope.STATUS_EMPTY and "planes" in empty.status_message
    assert polytope_problems(empty) == []
    arr = live.markers_for(stamp)
    for m in arr.markers:
        if m.ns == "frame/panda_hand_tcp":
            assert m.action == Marker.DELETE
    # planes in another frame are ignored (no tf here): the previous set stays
    live.planes.publish(_planes([0, 0, 1, 0.0], frame="world"))
    time.sleep(0.3)
    assert live.result(live.send()).status == ReachablePolytope.STATUS_EMPTY
    assert "'world' ignored" in live.node.output()
    # an empty message clears the dynamic planes
    live.planes.publish(_planes())
    time.sleep(0.3)
    back = live.result(live.send())
    assert back.status == ReachablePolytope.STATUS_OK
    assert back.volume == pytest.approx(free.volume, rel=0.05)


def test_environment_obstacles_cut_every_polytope_and_clear(live) -> None:
    """A box and a point cluster beside the tool and a sphere beside link 5: no polytope of
    the tick (end effector, link envelope) contains an obstacle point; an empty array clears
    them; a marker in another frame is rejected with a warning."""
    from reachable_space_ros.core.obstacles import Obstacle
    from reachable_space_ros.ros.obstacle_markers import obstacle_markers

    stamp = live.send()
    free = live.result(stamp)
    (free_link5,) = [p for p in _array_for(live, stamp).polytopes if p.frame == "panda_link5"]
    x = np.array([free.current_position.x, free.current_position.y, free.current_position.z])
    link5 = polytope_arrays(free_link5)[0].mean(axis=0)
    obs = [Obstacle.box("box", (0.1, 0.3, 0.3), x + [0.12, 0, 0]),
           Obstacle.convex("cloud", x + [0, 0, 0.1] + np.random.default_rng(1).normal(
               size=(40, 3)) * 0.01),
           Obstacle.sphere("ball", 0.03, link5 + [0, 0.15, 0])]
    msg = obstacle_markers(obs, "panda_link0")
    wrong = obstacle_markers([Obstacle.sphere("elsewhere", 0.1, x)], "world")
    msg.markers += wrong.markers
    live.obstacles.publish(msg)
    time.sleep(0.3)
    stamp = live.send()
    cut = live.result(stamp)
    arr = _array_for(live, stamp)
    assert cut.status == ReachablePolytope.STATUS_OK and cut.volume < free.volume
    for p in [cut] + list(arr.polytopes):
        _, _, n, d = polytope_arrays(p)
        assert polytope_problems(p) == []
        for ob in obs:
            inside = (ob.surface_points(200) @ n.T <= d - 1e-9).all(axis=1)
            assert not inside.any(), (p.frame, ob.name)
    assert "obstacle elsewhere/0 in frame 'world' ignored" in live.node.output()
    live.obstacles.publish(MarkerArray())
    time.sleep(0.3)
    back = live.result(live.send())
    assert back.volume == pytest.approx(free.volume, rel=0.05)


def _array_for(live, stamp: int) -> ReachablePolytopeArray:
    def found(ms):
        return any(stamp_to_ns(m.header.stamp) == stamp for m in ms)
    assert live.polys.wait_for(found, WAIT), live.node.output()[-3000:]
    return next(m for m in live.polys.messages if stamp_to_ns(m.header.stamp) == stamp)


def _set(live, client, **params):
    params = [Parameter(k.replace("__", "."), value=v) for k, v in params.items()]
    fut = client.set_parameters(params)
    deadline = time.monotonic() + 10
    while not fut.done() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert fut.done(), "set_parameters timed out"
    return fut.result().results


def test_parameter_changes_take_effect_or_are_rejected_with_reason(live) -> None:
    client = AsyncParameterClient(live.ros.node, "/reachable_space_node")
    assert client.wait_for_services(timeout_sec=10)
    before = live.result(live.send())
    (r,) = _set(live, client, horizon=0.1)
    assert r.successful, r.reason
    after = live.result(live.send())
    assert after.horizon == 0.1 and after.volume < 0.6 * before.volume
    (r,) = _set(live, client, payload__mass=3.0)
    assert r.successful, r.reason
    heavy = live.result(live.send())
    assert heavy.volume < after.volume  # a payload reduces the reachable space (Fig. 2)
    (r,) = _set(live, client, planes=[0.0, 0.0, 0.0, 1.0])
    assert not r.successful and "zero normal" in r.reason
    (r,) = _set(live, client, horizon=5.0)
    assert not r.successful and "range" in r.reason
    (r,) = _set(live, client, tolerance="coarse")
    assert not r.successful and "number" in r.reason
    (r,) = _set(live, client, end_effector_frame="panda_link7")
    assert not r.successful and "read-only" in r.reason
    (r,) = _set(live, client, model="quadratic")
    assert not r.successful and "unknown model 'quadratic'" in r.reason
    (r,) = _set(live, client, model="outer")
    assert r.successful, r.reason
    outer = live.result(live.send())  # the guaranteed outer bound, published the same way
    assert outer.status == ReachablePolytope.STATUS_OK and outer.lp_count == 0
    assert outer.volume > heavy.volume and len(outer.vertices) > 3 and len(outer.offsets) > 3
    results = _set(live, client, payload__mass=0.0, horizon=0.15, model="linear")
    assert all(r.successful for r in results)
    again = live.result(live.send())
    assert again.horizon == 0.15 and again.volume == pytest.approx(before.volume, rel=0.05)


def test_rate_limits_output_to_the_newest_state(live) -> None:
    client = AsyncParameterClient(live.ros.node, "/reachable_space_node")
    assert client.wait_for_services(timeout_sec=10)
    (r,) = _set(live, client, rate=20.0)
    assert r.successful, r.reason
    try:
        live.poly.clear()
        sent = []
        t0 = time.monotonic()
        while time.monotonic() - t0 < 1.0:  # 200 Hz input for 1 s
            sent.append(live.send())
            time.sleep(0.005)
        last = sent[-1]
        live.result(last, timeout=5.0)  # the newest state is always computed eventually
        stamps = sorted(live.stamps())
        assert 10 <= len(stamps) <= 30, len(stamps)   # ~20 Hz, far fewer than 200 inputs
        assert set(stamps) <= set(sent)
        st = live.diagnostics_after(time.monotonic(), lambda s: True)
        assert int(values(st)["total dropped"]) >= len(sent) - len(stamps) - 5
    finally:
        (r,) = _set(live, client, rate=0.0)
        assert r.successful


def test_rate_zero_burst_computes_the_newest_not_a_stale_queue(live) -> None:
    """States arriving during a computation are skipped (counted as dropped), never queued."""
    def totals() -> dict[str, int]:
        st = live.diagnostics_after(time.monotonic(), lambda s: True)
        return {k[len("total "):]: int(v) for k, v in values(st).items()
                if k.startswith("total ")}

    time.sleep(0.3)
    before = totals()
    live.poly.clear()
    sent = [live.send() for _ in range(40)]  # back to back: far faster than one tick
    live.result(sent[-1])                    # the newest is computed
    time.sleep(0.3)
    order = [stamp_to_ns(m.header.stamp) for m in live.poly.messages]
    assert order == sorted(set(order)) and set(order) <= set(sent)
    assert len(order) <= 20, f"{len(order)} of {len(sent)} states computed: a stale queue"
    after = totals()
    delta = {k: after.get(k, 0) - before.get(k, 0)
             for k in ("received", "dropped", "published", "read")}
    assert delta["received"] >= len(sent) - 2  # best effort on loopback: at most a rare loss
    assert delta["published"] == len(order)
    assert delta["dropped"] == delta["received"] - delta["published"]  # each one accounted
    assert delta["read"] == delta["published"]  # the engine's count: a dropped state is not read


def test_diagnostics_report_rates_latency_and_status(live) -> None:
    t = time.monotonic()
    for _ in range(20):
        live.send()
        time.sleep(0.02)
    st = live.diagnostics_after(t, lambda s: float(values(s)["input rate [Hz]"]) > 5)
    vals = values(st)
    assert st.name.startswith("reachable_space_node") and st.hardware_id == "panda"
    assert float(vals["output rate [Hz]"]) > 5
    assert 0 < float(vals["latency p50 [ms]"]) <= float(vals["latency p99 [ms]"]) < 1000
    assert vals["last status"] == "OK"
    assert st.level in (DiagnosticStatus.OK, DiagnosticStatus.WARN)
    # without input the status becomes WARN: "no joint states"
    time.sleep(0.6)
    stale = live.diagnostics_after(time.monotonic(), lambda s: True, timeout=3.0)
    assert stale.level == DiagnosticStatus.WARN and "no joint states" in stale.message


def test_no_nan_on_any_topic(live) -> None:
    for arr in live.polys.messages:
        for p in arr.polytopes:
            assert "non-finite number" not in polytope_problems(p)
    for arr in live.markers.messages:
        for m in arr.markers:
            assert all(math.isfinite(c) for pt in m.points for c in (pt.x, pt.y, pt.z))


def test_sigint_shuts_down_cleanly(live) -> None:
    """Last test of the module: SIGINT -> exit code 0, no traceback; the tick trace
    (TRACE_ENV) written on the way out: a row per published polytope, its times in order, and
    the planes messages the tests sent."""
    published = live.stamps()
    code = live.node.stop(signal.SIGINT)
    out = live.node.output()
    assert code == 0, out[-3000:]
    assert "Traceback" not in out, out[-3000:]
    with open(live.trace, encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert rows and tuple(rows[0]) == TRACE_COLUMNS
    ticks = {int(r["stamp_ns"]): r for r in rows if r["event"] == "tick"}
    assert published <= set(ticks)
    for stamp in published:
        r = ticks[stamp]
        t = [float(r[c]) for c in TRACE_COLUMNS[2:]]
        assert t == sorted(t) and t[-1] - t[0] < 60.0, r
    assert any(r["event"] == "planes" and float(r["done"]) >= float(r["start"]) for r in rows)
