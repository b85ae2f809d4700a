"""ros/cdr.py and the writers built on it (polytopes, markers) against two other CDR encoders.

Each case is checked two ways: rclpy decodes our bytes to the expected field values, and
rosbags (an independent pure-Python CDR implementation, which zero-fills padding as we do)
re-encodes what it decodes from them to exactly our bytes. (rclpy's own bytes differ from both
in the padding bytes only: Fast CDR leaves them uninitialised; checked too.)
"""
from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from reachable_space_msgs.msg import ReachablePolytope, ReachablePolytopeArray
from reachable_space_ros.bag.typestore import typestore
from reachable_space_ros.core.hull import convex_hull
from reachable_space_ros.core.polytope import Polytope, Status
from reachable_space_ros.ros.cdr import CdrWriter
from reachable_space_ros.ros.messages import (
    polytope_from_msg,
    polytope_members,
    polytope_to_cdr,
    polytopes_to_array_cdr,
)


def _polytope(status: Status = Status.OK, frame: str = "panda_hand_tcp", kind: str = "frame",
              seed: int = 0, message: str = "") -> Polytope:
    rng = np.random.default_rng(seed)
    h = convex_hull(rng.normal(size=(12 + seed, 3)))
    return Polytope(vertices=h.vertices, triangles=h.triangles, normals=h.normals,
                    offsets=h.offsets, volume=h.volume, status=status, status_message=message,
                    frame=frame, kind=kind, horizon=0.2, tolerance=1e-3, lp_count=57 + seed,
                    max_gap=4e-4, compute_ms=0.61, current_position=rng.normal(size=3),
                    free_position=rng.normal(size=3))


def _same_as_rclpy(data: bytes, msg_type):
    """``data`` decoded by rclpy, after checking it is canonical CDR (module docstring)."""
    store = typestore()
    name = f"reachable_space_msgs/msg/{msg_type.__name__}"
    assert store.serialize_cdr(store.deserialize_cdr(data, name), name).tobytes() == data
    msg = deserialize_message(data, msg_type)
    theirs = serialize_message(msg)
    assert len(theirs) == len(data)
    assert all(a == b or a == 0 for a, b in zip(data, theirs))  # differences: padding only
    return msg


# frame names of every length mod 8 shift the alignment of everything after them
@pytest.mark.parametrize("frame", ["", "a", "ab", "abc", "link", "panda", "é-link", "abcdefgh"])
@pytest.mark.parametrize("stamp_ns", [0, 1, 1_797_172_114_093_668_926])
def test_polytope_bytes_equal_rclpy(frame: str, stamp_ns: int) -> None:
    p = _polytope(frame=frame, message="not certified (iteration limit)")
    msg = _same_as_rclpy(polytope_to_cdr(p, stamp_ns, "robot1/" + frame), ReachablePolytope)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == divmod(stamp_ns, 10**9)
    assert msg.header.frame_id == "robot1/" + frame and msg.frame == frame
    back = polytope_from_msg(msg)
    np.testing.assert_array_equal(back.vertices, p.vertices)
    np.testing.assert_array_equal(back.triangles, p.triangles)
    np.testing.assert_array_equal(back.normals, p.normals)
    np.testing.assert_array_equal(back.offsets, p.offsets)
    np.testing.assert_array_equal(back.current_position, p.current_position)
    np.testing.assert_array_equal(back.free_position, p.free_position)
    assert (back.volume, back.max_gap, back.lp_count, back.status) == (
        p.volume, p.max_gap, p.lp_count, Status.OK)
    assert (msg.horizon, msg.tolerance, msg.compute_time) == (0.2, 1e-3, 0.61e-3)
    assert msg.status_message == "not certified (iteration limit)"


@pytest.mark.parametrize("status", [Status.DEGENERATE, Status.EMPTY, Status.FAILED])
def test_other_statuses(status: Status) -> None:
    p = _polytope(status=status, message="why")
    msg = _same_as_rclpy(polytope_to_cdr(p, 5, "base"), ReachablePolytope)
    assert msg.status == status and msg.status_message == "why"
    geometry = status == Status.DEGENERATE
    assert (len(msg.vertices) > 0) == geometry and (len(msg.offsets) > 0) == geometry
    assert msg.volume == 0.0  # only an OK polytope has a volume


def test_non_finite_numbers_become_failed_without_geometry() -> None:
    p = _polytope()
    p.vertices[0, 1] = math.nan
    p.horizon = math.inf
    msg = _same_as_rclpy(polytope_to_cdr(p, 5, "base"), ReachablePolytope)
    assert msg.status == ReachablePolytope.STATUS_FAILED
    assert "non-finite" in msg.status_message
    assert not msg.vertices and not msg.triangles and not msg.normals and not msg.offsets
    assert msg.horizon == 0.0 and msg.volume == 0.0


def test_array_of_polytopes_equals_rclpy() -> None:
    parts = [_polytope(frame="panda_hand_tcp"),
             _polytope(status=Status.EMPTY, frame="abc", kind="segment", seed=1),
             _polytope(frame="panda_link5", kind="box", seed=2, message="clamped"),
             _polytope(frame="arm", kind="arm", seed=3)]
    msg = _same_as_rclpy(polytopes_to_array_cdr(parts, 42, "base"), ReachablePolytopeArray)
    assert [m.frame for m in msg.polytopes] == ["panda_hand_tcp", "abc", "panda_link5", "arm"]
    assert [m.kind for m in msg.polytopes] == [ReachablePolytope.KIND_FRAME,
                                               ReachablePolytope.KIND_LINK_SEGMENT,
                                               ReachablePolytope.KIND_LINK_BOX,
                                               ReachablePolytope.KIND_ARM]
    for m, p in zip(msg.polytopes, parts):
        assert len(m.vertices) == (len(p.vertices) if p.status == Status.OK else 0)
    empty = _same_as_rclpy(polytopes_to_array_cdr([], 42, "b"), ReachablePolytopeArray)
    assert empty.polytopes == []


# base frames whose length puts the array's first polytope 8-aligned or 4 bytes off it
@pytest.mark.parametrize("frame_id", ["b", "base", "panda_link0", "robot1/panda_link0"])
def test_one_members_tuple_serves_the_polytope_and_its_array(frame_id: str) -> None:
    """The members computed once (the tick's end effector) give the bytes of the polytope alone
    and inside the array, where its 8-byte members land at another alignment."""
    ee, other = _polytope(), _polytope(frame="panda_link5", kind="box", seed=2)
    members = polytope_members(ee, True)
    alone = polytope_to_cdr(ee, 42, frame_id, members=members)
    assert alone == polytope_to_cdr(ee, 42, frame_id)
    array = polytopes_to_array_cdr([ee, other], 42, frame_id, [True, None], [members, None])
    assert array == polytopes_to_array_cdr([ee, other], 42, frame_id)
    msg = _same_as_rclpy(array, ReachablePolytopeArray)
    np.testing.assert_array_equal(polytope_from_msg(msg.polytopes[0]).vertices, ee.vertices)
    assert msg.polytopes[1].frame == "panda_link5"


def test_writer_aligns_relative_to_the_encapsulation_header() -> None:
    w = CdrWriter()
    w.u8(7)
    w.f64(1.5)
    w.u32(3)
    data = w.data()
    assert data[:4] == b"\x00\x01\x00\x00"
    assert data[4:] == bytes([7]) + bytes(7) + np.float64(1.5).tobytes() + (3).to_bytes(
        4, "little"
    )


def test_marker_array_equals_rclpy_and_keeps_the_marker_rules() -> None:
    from visualization_msgs.msg import Marker, MarkerArray

    from reachable_space_ros.ros.markers import MarkerStyle, marker_array_cdr

    shown = MarkerStyle(show_vertices=True)
    items = [(_polytope(frame="panda_hand_tcp"), shown),
             (_polytope(status=Status.EMPTY, frame="abc", kind="segment", seed=1), MarkerStyle()),
             (_polytope(frame="panda_link5", kind="box", seed=2), MarkerStyle(show_volume=False))]
    data = marker_array_cdr(items, 1_797_172_114_093_668_926, "robot1/panda_link0",
                            clear=["frame/gone"])
    store = typestore()
    name = "visualization_msgs/msg/MarkerArray"
    assert store.serialize_cdr(store.deserialize_cdr(data, name), name).tobytes() == data
    msg = deserialize_message(data, MarkerArray)
    assert len(msg.markers) == 16
    by_key = {(m.ns, m.id): m for m in msg.markers}
    assert set(by_key) == {(ns, i) for ns in ("frame/panda_hand_tcp", "segment/abc",
                                              "box/panda_link5", "frame/gone") for i in range(4)}
    for m in msg.markers:
        assert m.header.frame_id == "robot1/panda_link0"
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == (1_797_172_114, 93_668_926)
        assert m.pose.orientation.w == 1.0 and m.color.a > 0 and not m.frame_locked
        assert m.lifetime.sec == 0 and m.lifetime.nanosec == 0
    mesh = by_key[("frame/panda_hand_tcp", 0)]
    p = items[0][0]
    assert mesh.type == Marker.TRIANGLE_LIST and mesh.action == Marker.ADD
    pts = np.array([[q.x, q.y, q.z] for q in mesh.points])
    np.testing.assert_array_equal(pts, p.vertices[p.triangles].reshape(-1, 3))
    assert np.allclose([mesh.color.r, mesh.color.g, mesh.color.b, mesh.color.a],
                       shown.mesh_color)  # float32 on the wire
    assert by_key[("frame/panda_hand_tcp", 1)].type == Marker.LINE_LIST
    assert by_key[("frame/panda_hand_tcp", 1)].scale.x == shown.edge_width
    assert len(by_key[("frame/panda_hand_tcp", 2)].points) == len(p.vertices)
    text = by_key[("frame/panda_hand_tcp", 3)]
    assert text.type == Marker.TEXT_VIEW_FACING and text.text.startswith("panda_hand_tcp: ")
    assert text.pose.position.z > p.vertices[:, 2].max()
    assert all(by_key[("segment/abc", i)].action == Marker.DELETE for i in range(4))
    assert all(by_key[("frame/gone", i)].action == Marker.DELETE for i in range(4))
    assert by_key[("box/panda_link5", 2)].action == Marker.DELETE       # vertices off
    assert by_key[("box/panda_link5", 3)].action == Marker.DELETE       # volume text off
    empty = deserialize_message(marker_array_cdr([], 0, "b"), MarkerArray)
    assert empty.markers == []


def test_marker_gathers_its_points_by_index_like_numpy() -> None:
    """CdrWriter.marker with ``index`` writes the bytes of ``points[index]`` (C gather); an
    index outside the points is an IndexError, never a read past the array."""
    points = np.random.default_rng(3).normal(size=(7, 3))
    index = np.array([[0, 6, 2], [5, 5, 1]], np.int64)
    blocks = (b"ab\x00\x00", np.arange(10.0), b"\x01\x02\x03\x04", b"z")

    def marker(*tail) -> bytes:
        w = CdrWriter()
        w.u8(1)  # the marker starts misaligned: alignment is the writer's
        names, pose_scale, color, text = blocks
        w.marker(5_000_000_123, names, pose_scale, color, *tail[:1], text, *tail[1:])
        return w.data()

    assert marker(points, index) == marker(points[index].reshape(-1, 3))
    assert marker(points, index[:0]) == marker(np.zeros((0, 3)))
    assert marker(points, None) == marker(points)
    for bad in (np.array([7]), np.array([-1])):
        with pytest.raises(IndexError):
            marker(points, bad)


def test_marker_style_defaults_are_the_node_parameters() -> None:
    """MarkerStyle's defaults come from the parameter table, and from_config maps each field."""
    from reachable_space_ros.app.config import NodeConfig
    from reachable_space_ros.ros.markers import MarkerStyle

    assert MarkerStyle.from_config(NodeConfig(), "ee") == MarkerStyle()
    red = NodeConfig(markers_mesh_color=(1.0, 0.0, 0.0, 1.0), markers_edge_width=0.01)
    assert MarkerStyle.from_config(red, "ee") == MarkerStyle(mesh_color=(1.0, 0.0, 0.0, 1.0),
                                                             edge_width=0.01)


def test_environment_planes_read_from_bytes_like_rclpy_decodes_them() -> None:
    """The node reads EnvironmentPlanes from the bytes (ros/cdr.py): same frame and coefficients
    as rclpy's decoder, for several frame-name lengths (alignment) and plane counts."""
    import numpy as np
    from rclpy.serialization import serialize_message

    from reachable_space_ros.ros.cdr import read_environment_planes
    from reachable_space_ros.ros.messages import planes_from_msg, planes_from_rows, planes_to_msg

    rng = np.random.default_rng(3)
    for frame, k in (("", 0), ("a", 1), ("panda_link0", 7), ("abc", 1000)):
        A, b = rng.normal(size=(k, 3)), rng.normal(size=k)
        msg = planes_to_msg(A, b, 123_456_789, frame)
        got_frame, rows = read_environment_planes(serialize_message(msg))
        assert got_frame == frame
        np.testing.assert_array_equal(rows, np.array([p.coef for p in msg.planes]).reshape(-1, 4))
        a, c = planes_from_rows(rows, got_frame), planes_from_msg(msg)
        assert len(a) == len(c) and a.rejected == c.rejected
    bad = planes_to_msg(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), np.zeros(2))
    reading = planes_from_rows(read_environment_planes(serialize_message(bad))[1])
    assert len(reading) == 1 and "zero normal" in reading.rejected[0]
    with pytest.raises(ValueError):
        read_environment_planes(serialize_message(msg)[:40])


@pytest.mark.parametrize("frame", ["", "a", "ab", "abc", "base"])
def test_joint_state_read_from_bytes_like_rclpy_decodes_it(frame: str) -> None:
    from sensor_msgs.msg import JointState

    from reachable_space_ros.ros.cdr import read_joint_state

    rng = np.random.default_rng(len(frame))
    for names, vel in ((["j1", "joint_22", "é"], True), (["j1", "joint_22", "é"], False),
                       (["a"], True), ([], False), (["j1", "joint_22", "é"], True)):
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = 1_700_000_123, 999_999_999
        msg.header.frame_id = frame
        msg.name = names
        msg.position = rng.normal(size=len(names)).tolist()
        msg.velocity = rng.normal(size=len(names)).tolist() if vel else []
        msg.effort = [1.0] * len(names)
        data = serialize_message(msg)
        got_names, position, velocity, stamp = read_joint_state(data)  # names cached on repeats
        assert got_names == names
        assert position.tolist() == list(msg.position)
        assert velocity.tolist() == list(msg.velocity)
        assert stamp == 1_700_000_123 * 10**9 + 999_999_999
        for cut in range(len(data)):  # truncated anywhere: an error, never other values
            try:
                short = read_joint_state(data[:cut])
            except (ValueError, struct.error):
                continue
            # only bytes after the message (rclpy's buffer keeps a few) may be missing
            assert short[0] == names and short[1].tolist() == list(msg.position)
            assert short[2].tolist() == list(msg.velocity)


def _facet_edges_reference(v: np.ndarray, t: np.ndarray) -> np.ndarray:
    """ros/markers.py facet_edges' contract, written plainly: the undirected triangle edges
    sorted stably by (low, high); an edge equal to the next one is shared and kept when its two
    triangles' unit normals differ (a crease), then the unshared edges, each group in order."""
    d1, d2 = v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]
    n = np.cross(d1, d2)
    n = n / np.maximum(np.sqrt((n[:, 0] ** 2 + n[:, 1] ** 2) + n[:, 2] ** 2), 1e-300)[:, None]
    lo = np.sort(t[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    order = np.lexsort((lo[:, 1], lo[:, 0]))  # stable
    s, tri = lo[order], order // 3
    paired = np.zeros(len(s), bool)
    creases = []
    for k in range(len(s) - 1):
        if (s[k] == s[k + 1]).all():
            paired[k] = paired[k + 1] = True
            p, q = n[tri[k]], n[tri[k + 1]]
            if (p[0] * q[0] + p[1] * q[1]) + p[2] * q[2] < 1.0 - 1e-6:
                creases.append(s[k])
    return np.array(creases + list(s[~paired]), dtype=np.int64).reshape(-1, 2)


def test_facet_edges_follow_their_contract_on_small_and_large_meshes() -> None:
    from scipy.spatial import ConvexHull

    from reachable_space_ros.ros.markers import facet_edges

    def outward(v: np.ndarray) -> np.ndarray:  # qhull's triangles, wound counter-clockwise
        h = ConvexHull(v)
        t = h.simplices.copy()
        n = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
        flip = np.einsum("ij,ij->i", n, h.equations[:, :3]) < 0
        t[flip] = t[flip][:, ::-1]
        return t

    rng = np.random.default_rng(5)
    box = np.array([[x, y, z] for x in (0, 2) for y in (0, 1) for z in (0, 3)], float)
    meshes = [(box, outward(box))]  # two coplanar triangles per side: only the 12 box edges
    for n in (4, 30, 300, 3000):  # up to 6,000 triangles: keys of several radix digits
        pts = rng.normal(size=(n, 3))
        pts /= np.linalg.norm(pts, axis=1)[:, None]
        meshes.append((pts, outward(pts)))
    meshes.append((rng.normal(size=(40, 3)), rng.integers(0, 40, size=(90, 3))))  # a soup
    for v, t in meshes:
        t = np.ascontiguousarray(t, dtype=np.int64)
        np.testing.assert_array_equal(facet_edges(v, t), _facet_edges_reference(v, t))
    assert len(facet_edges(*meshes[0])) == 12


def test_tick_outputs_build_only_the_topics_read() -> None:
    """TickOutputs.rest(read=...) (the node: the topics with subscribers) builds nothing for
    an unread topic, and the markers it builds after skipped ticks are the bytes of one that
    built the same ticks but the skipped ones (the namespaces gone since are deleted all the
    same); read=None: all."""
    from reachable_space_ros.app.config import NodeConfig
    from reachable_space_ros.app.engine import TickResult
    from reachable_space_ros.ros.tick_outputs import TickOutputs
    from reachable_space_ros.ros.topics import MARKERS_TOPIC, POLYTOPES_TOPIC

    config = NodeConfig()
    ee, env = _polytope(seed=1), _polytope(frame="panda_link4", kind="box", seed=2)
    with_env = TickResult(1, [ee, env], None, 0.5)
    without = TickResult(2, [ee], None, 0.5)
    lazy, every = TickOutputs(), TickOutputs()
    assert [t for t, _ in every.rest(with_env, "base", config)] == [POLYTOPES_TOPIC,
                                                                    MARKERS_TOPIC]
    assert lazy.rest(with_env, "base", config, read=[MARKERS_TOPIC]) == \
        [(MARKERS_TOPIC, every._markers.tick(with_env, 1, "base", config, [True, True]))]
    assert lazy.rest(without, "base", config, read=()) == []   # nobody reads: nothing built
    mine = lazy.rest(without, "base", config, read=[POLYTOPES_TOPIC, MARKERS_TOPIC])
    theirs = every.rest(without, "base", config)
    assert mine == theirs and len(mine) == 2
    assert b"box/panda_link4" in mine[1][1]   # its markers deleted, skipped ticks or not


def test_text_pose_is_numpys_mean_and_max_of_the_vertices() -> None:
    """The volume text's pose and scale from C: numpy's mean x, y and max z + 1.5 size of the
    vertices to the bit, identity orientation, uniform scale; no vertices: ValueError."""
    from reachable_space_ros.ros import _cdr

    rng = np.random.default_rng(3)
    for count in (1, 2, 7, 40, 600):
        verts = rng.normal(size=(count, 3)) * rng.uniform(0.01, 5.0)
        verts[0, 2] = -0.0  # a signed zero stays what numpy makes of it
        size = float(rng.uniform(0.01, 0.1))
        want = np.array([0, 0, 0, 0, 0, 0, 1, size, size, size], float)
        want[:3] = verts.mean(axis=0)
        want[2] = verts[:, 2].max() + 1.5 * size
        assert _cdr.text_pose(verts, size) == want.astype("<f8").tobytes()
    with pytest.raises(ValueError):
        _cdr.text_pose(np.zeros((0, 3)), 0.05)
