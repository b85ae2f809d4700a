"""The node-test checkers (test/support/node_harness.py) catch what they are meant to catch."""
from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import Point
from visualization_msgs.msg import Marker

from support.node_harness import marker_problems, polytope_problems


def _good_triangles() -> Marker:
    m = Marker(type=Marker.TRIANGLE_LIST, action=Marker.ADD)
    m.header.frame_id = "base"
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = 1.0
    m.color.a = 0.5
    m.points = [Point(x=0.0), Point(x=1.0), Point(y=1.0)]
    return m


@pytest.mark.parametrize("breakage", [
    lambda m: m.points.append(Point()),
    lambda m: setattr(m.color, "a", 0.0),
    lambda m: setattr(m.pose.orientation, "w", 0.0),
    lambda m: setattr(m.scale, "x", 0.0),
    lambda m: setattr(m.points[0], "x", float("nan")),
    lambda m: setattr(m.header, "frame_id", ""),
    lambda m: setattr(m, "frame_locked", True),
])
def test_marker_checker_catches_what_rviz_rejects(breakage) -> None:
    m = _good_triangles()
    assert marker_problems(m) == []
    breakage(m)
    assert marker_problems(m)


def test_polytope_checker_catches_inconsistent_representations() -> None:
    from reachable_space_ros.core.hull import convex_hull
    from reachable_space_ros.core.polytope import Polytope, Status
    from reachable_space_ros.ros.messages import polytope_to_msg

    cube = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    h = convex_hull(cube)
    p = Polytope(vertices=h.vertices, triangles=h.triangles, normals=h.normals,
                 offsets=h.offsets, volume=h.volume, status=Status.OK, horizon=0.1,
                 tolerance=1e-3)
    msg = polytope_to_msg(p, 0, "base")
    assert polytope_problems(msg) == []
    msg.volume = 2.0
    assert polytope_problems(msg)
    msg = polytope_to_msg(p, 0, "base")
    msg.offsets = list(np.asarray(msg.offsets) - 0.1)  # H-rep shrunk: vertices outside
    assert polytope_problems(msg)
    msg = polytope_to_msg(p, 0, "base")
    msg.triangles = list(np.asarray(msg.triangles).reshape(-1, 3)[:, ::-1].ravel())
    assert polytope_problems(msg)  # inward winding
