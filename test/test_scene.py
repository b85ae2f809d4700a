"""The scene bag replayed (what the node publishes): every end-effector polytope excludes every
obstacle of its time, and the obstacles do cut it; the MarkerArray decoding of every marker
type."""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from geometry_msgs.msg import Point
from rclpy.serialization import deserialize_message
from visualization_msgs.msg import Marker, MarkerArray

from reachable_space_msgs.msg import ReachablePolytope
from reachable_space_ros.bag.bagio import read_bag
from reachable_space_ros.core.obstacles import Obstacle
from reachable_space_ros.ros.messages import polytope_from_msg
from reachable_space_ros.ros.obstacle_markers import obstacle_markers, obstacles_from_markers
from support.goldens import replay_bundled

FRAMES = ("", "panda_link0")


def _markers_at(bag: Path) -> list[tuple[int, list[Obstacle]]]:
    out = []
    for m in read_bag(bag, ["/environment_obstacles"]):
        reading = obstacles_from_markers(deserialize_message(m.data, MarkerArray), FRAMES)
        assert not reading.rejected
        out.append((m.timestamp, reading.obstacles))
    return out


def test_replayed_scene_polytopes_exclude_the_obstacles():
    with tempfile.TemporaryDirectory() as tmp:
        summary = replay_bundled("panda_scene", Path(tmp))
        out = Path(tmp) / "panda_scene"
        sets = _markers_at(out)
        polys = [(m.timestamp, polytope_from_msg(deserialize_message(m.data, ReachablePolytope)))
                 for m in read_bag(out, ["/reachable_space/polytope"])]
    assert summary.polytopes == len(polys) > 100
    assert set(summary.statuses) == {"OK"}
    cut_by = set()
    for stamp, poly in polys:
        earlier = [obs for t, obs in sets if t <= stamp]   # the replay applies them in order
        current = earlier[-1] if earlier else []
        for ob in current:
            pts = ob.surface_points(400)
            assert not poly.contains(pts, tol=-1e-9).any(), (stamp, ob.name)
            # a facet on this obstacle's plane: the obstacle cut the polytope
            inside = pts @ poly.normals.T - poly.offsets       # > 0: beyond facet k
            if (np.abs(inside.min(axis=0)) < 1e-6).any():
                cut_by.add(ob.name.split("/")[0])
    assert cut_by == {"table", "box", "cluster"}


def test_every_marker_type_round_trips_and_bad_markers_are_rejected():
    obs = [Obstacle.box("b", (0.1, 0.2, 0.3), (1, 2, 3), (0.1, 0.2, 0.3, 0.9)),
           Obstacle.sphere("s", 0.05, (0, 0, 1)),
           Obstacle.ellipsoid("e", (0.05, 0.1, 0.2), (0, 1, 0)),
           Obstacle.cylinder("c", 0.04, 0.5, (1, 0, 0), (0, 0.7, 0, 0.7)),
           Obstacle.convex("p", np.random.default_rng(0).normal(size=(20, 3)))]
    msg = obstacle_markers(obs, "panda_link0")
    tri = Marker(type=Marker.TRIANGLE_LIST, id=9)
    tri.header.frame_id = "panda_link0"
    tri.pose.position.z = 1.0
    tri.points = [Point(x=0.0, y=0.0, z=0.0), Point(x=1.0, y=0.0, z=0.0),
                  Point(x=0.0, y=1.0, z=0.0)]
    msg.markers.append(tri)
    bad_frame = Marker(type=Marker.CUBE, id=10)
    bad_frame.header.frame_id = "world"
    bad_frame.scale.x = bad_frame.scale.y = bad_frame.scale.z = 1.0
    zero = Marker(type=Marker.SPHERE, id=11)
    zero.header.frame_id = "panda_link0"
    arrow = Marker(type=Marker.ARROW, id=12)
    arrow.header.frame_id = "panda_link0"
    deleted = Marker(type=Marker.CUBE, id=13, action=Marker.DELETE)
    msg.markers += [bad_frame, zero, arrow, deleted]
    reading = obstacles_from_markers(msg, FRAMES)
    assert [o.kind for o in reading.obstacles] == ["box", "sphere", "ellipsoid", "cylinder",
                                                  "convex", "convex"]
    for a, b in zip(obs, reading.obstacles):
        np.testing.assert_allclose(a.surface_points(50), b.surface_points(50), atol=1e-9)
    np.testing.assert_allclose(reading.obstacles[-1].points[:, 2], 1.0)   # the pose applied
    assert len(reading.rejected) == 3
    assert any("frame 'world'" in r for r in reading.rejected)
    assert any("size" in r for r in reading.rejected)
    assert any("type 0" in r for r in reading.rejected)
