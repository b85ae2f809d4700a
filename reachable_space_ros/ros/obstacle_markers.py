"""environment_obstacles (visualization_msgs/MarkerArray) -> core Obstacles.

Why a MarkerArray and not a message of our own: every ROS tool already draws it (rviz2,
Foxglove), perception pipelines and MoveIt scenes are easily republished as one, and the user
sees exactly the obstacles the node uses. One message is the whole obstacle set (it replaces the
previous one); an empty array clears it.

Marker types (pose and scale as rviz2 draws them, in the marker's frame, which must be the
node's base frame):

- CUBE: a box of edge lengths scale.x/y/z at the pose;
- SPHERE: a sphere of diameter scale.x (an ellipsoid of diameters scale.x/y/z when they differ);
- CYLINDER: diameter max(scale.x, scale.y) (an elliptic one is bounded by the round one),
  height scale.z along the pose's z axis;
- POINTS and TRIANGLE_LIST: the convex hull of `points` placed by the pose (a point cloud, a
  mesh; conservative for non-convex shapes).

Markers with action DELETE / DELETEALL are ignored (the next message is the new set). A malformed
marker (non-finite numbers, a scale <= 0, no points, an unsupported type, another frame) is
rejected with its reason; the others are used.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from reachable_space_ros.core.obstacles import Obstacle, ObstacleError, _rotation

__all__ = ["ObstaclesReading", "obstacles_from_markers", "obstacle_markers"]

CUBE, SPHERE, CYLINDER, POINTS, TRIANGLE_LIST = 1, 2, 3, 8, 11
ADD, DELETE, DELETEALL = 0, 2, 3
_TYPES = {CUBE: "CUBE", SPHERE: "SPHERE", CYLINDER: "CYLINDER", POINTS: "POINTS",
          TRIANGLE_LIST: "TRIANGLE_LIST"}


@dataclass
class ObstaclesReading:
    """Obstacles of one environment_obstacles message (base frame)."""

    obstacles: list[Obstacle]
    rejected: list[str] = field(default_factory=list)   # one reason per rejected marker

    def __len__(self) -> int:
        return len(self.obstacles)


def _marker_obstacle(m) -> Obstacle:
    name = f"{m.ns}/{m.id}" if m.ns else str(m.id)
    p, o, s = m.pose.position, m.pose.orientation, m.scale
    pos = np.array([p.x, p.y, p.z], float)
    quat = (o.x, o.y, o.z, o.w)
    if not any(quat):          # an unset orientation means identity in rviz2
        quat = (0.0, 0.0, 0.0, 1.0)
    scale = np.array([s.x, s.y, s.z], float)
    if m.type == CUBE:
        return Obstacle.box(name, scale, pos, quat)
    if m.type == SPHERE:
        if np.allclose(scale, scale[0]):
            return Obstacle.sphere(name, 0.5 * scale[0], pos)
        return Obstacle.ellipsoid(name, 0.5 * scale, pos, quat)
    if m.type == CYLINDER:
        return Obstacle.cylinder(name, 0.5 * max(scale[0], scale[1]), scale[2], pos, quat)
    if m.type in (POINTS, TRIANGLE_LIST):
        pts = np.array([[q.x, q.y, q.z] for q in m.points], float).reshape(-1, 3)
        if pts.shape[0] == 0:
            raise ObstacleError(f"obstacle {name!r}: {_TYPES[m.type]} without points")
        return Obstacle.convex(name, pts @ _rotation(quat).T + pos)
    raise ObstacleError(f"obstacle {name!r}: marker type {m.type} is not supported (CUBE, "
                        "SPHERE, CYLINDER, POINTS, TRIANGLE_LIST)")


def obstacles_from_markers(msg, allowed_frames: tuple[str, ...]) -> ObstaclesReading:
    """The obstacles of a MarkerArray whose markers are in one of `allowed_frames` (module
    docstring); the others are rejected with their reason."""
    obstacles, rejected = [], []
    for m in msg.markers:
        if m.action in (DELETE, DELETEALL):
            continue
        if m.header.frame_id not in allowed_frames:
            rejected.append(f"obstacle {m.ns}/{m.id} in frame {m.header.frame_id!r} ignored: it "
                            f"must be in the base frame {allowed_frames[-1]!r}")
            continue
        try:
            obstacles.append(_marker_obstacle(m))
        except ObstacleError as exc:
            rejected.append(str(exc))
    return ObstaclesReading(obstacles, rejected)


def obstacle_markers(obstacles, frame_id: str, stamp_ns: int = 0):
    """A MarkerArray drawing `obstacles` (core Obstacles) the way obstacles_from_markers reads
    them back (the simulated scene publishes its obstacles with it); namespace = the obstacle's
    name, so it reads back as "name/index"."""
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray

    out = MarkerArray()
    stamp = Time(sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000))
    for i, ob in enumerate(obstacles):
        m = Marker()
        m.header.frame_id, m.header.stamp = frame_id, stamp
        m.ns, m.id, m.action = ob.name, i, ADD
        m.color.r, m.color.g, m.color.b, m.color.a = 0.55, 0.55, 0.6, 0.8
        m.pose.orientation.w = 1.0
        if ob.kind == "convex":
            m.type = POINTS
            m.scale.x = m.scale.y = 0.01
            m.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in ob.points]
        else:
            m.pose.position.x, m.pose.position.y, m.pose.position.z = map(float, ob.position)
            qx, qy, qz, qw = _quaternion(ob.rotation)
            o = m.pose.orientation
            o.x, o.y, o.z, o.w = qx, qy, qz, qw
            if ob.kind == "box":
                m.type = CUBE
                m.scale.x, m.scale.y, m.scale.z = ob.size
            elif ob.kind in ("sphere", "ellipsoid"):
                m.type = SPHERE
                d = [2 * s for s in (ob.size * 3 if ob.kind == "sphere" else ob.size)]
                m.scale.x, m.scale.y, m.scale.z = d
            else:
                m.type = CYLINDER
                m.scale.x = m.scale.y = 2 * ob.size[0]
                m.scale.z = ob.size[1]
        out.markers.append(m)
    return out


def _quaternion(R: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix."""
    w = np.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    x = np.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2
    y = np.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2
    z = np.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2
    x = np.copysign(x, R[2, 1] - R[1, 2])
    y = np.copysign(y, R[0, 2] - R[2, 0])
    z = np.copysign(z, R[1, 0] - R[0, 1])
    return float(x), float(y), float(z), float(w)
