"""Conversions between core objects and ROS messages (stateless functions, no node needed).

API (used by the node and by bag/replay.py):

- ``polytope_to_msg(p, stamp_ns, frame_id) -> ReachablePolytope``; a polytope with any non-finite
  number is sent as STATUS_FAILED without geometry (no NaN ever reaches a topic).
- ``polytope_from_msg(msg) -> Polytope`` (geometry, status, kind, metadata; ``torques`` empty).
- ``polytopes_to_array_msg(polytopes, stamp_ns, frame_id) -> ReachablePolytopeArray`` and
  ``polytopes_from_array_msg(msg) -> list[Polytope]``.
- ``planes_from_msg(msg) -> PlanesReading``: EnvironmentPlanes (``c0 x + c1 y + c2 z + c3 <= 0``)
  -> unit-normal ``A x <= b`` with the rejected planes and why; ``planes_to_msg(A, b, stamp_ns,
  frame_id)`` the other way.
- ``joint_state_fields(msg) -> (names, position, velocity, stamp_ns)``; ``joint_state_msg(...)``.
- ``stamp_to_ns(stamp)`` / ``ns_to_stamp(ns)``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Vector3
from reachable_space_msgs.msg import (EnvironmentPlanes, ReachablePolytope,
                                      ReachablePolytopeArray)
from sensor_msgs.msg import JointState
from shape_msgs.msg import Plane

from reachable_space_ros.core.planes import PlaneError, Planes
from reachable_space_ros.core.polytope import Polytope, Status

KIND_TO_MSG = {"frame": ReachablePolytope.KIND_FRAME,
               "segment": ReachablePolytope.KIND_LINK_SEGMENT,
               "box": ReachablePolytope.KIND_LINK_BOX,
               "arm": ReachablePolytope.KIND_ARM}
MSG_TO_KIND = {v: k for k, v in KIND_TO_MSG.items()}


# ----------------------------------------------------------------------------- stamps
def stamp_to_ns(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> Time:
    ns = max(int(ns), 0)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


# ----------------------------------------------------------------------------- polytopes
def _xyz_builder(cls):
    """A fast constructor of ``cls(x=, y=, z=)`` (Point, Vector3) from three floats.

    The generated ``__init__`` and property setters cost ~0.7 µs per message; markers carry
    hundreds of points per tick, so set the slots directly. Verified once against the regular
    constructor (same serialized bytes); if rosidl's layout ever differs, use the constructor.
    """
    from rclpy.serialization import serialize_message

    new = cls.__new__

    def fast(x: float, y: float, z: float):
        m = new(cls)
        m._x, m._y, m._z, m._check_fields = x, y, z, False
        return m

    try:
        if serialize_message(fast(0.5, -1.25, 2.0)) == serialize_message(cls(x=0.5, y=-1.25, z=2.0)):
            return fast
    except (AttributeError, TypeError):
        pass
    return lambda x, y, z: cls(x=x, y=y, z=z)


_make_point = _xyz_builder(Point)
_make_vector3 = _xyz_builder(Vector3)


def points_from_array(arr: np.ndarray) -> list[Point]:
    """(N, 3) finite array -> geometry_msgs/Point list."""
    return [_make_point(x, y, z) for x, y, z in np.asarray(arr, float).reshape(-1, 3).tolist()]


def vectors_from_array(arr: np.ndarray) -> list[Vector3]:
    """(N, 3) finite array -> geometry_msgs/Vector3 list."""
    return [_make_vector3(x, y, z) for x, y, z in np.asarray(arr, float).reshape(-1, 3).tolist()]


def _point(v) -> Point:
    x, y, z = (float(c) for c in np.asarray(v, float).reshape(3))
    return Point(x=x, y=y, z=z)


def _vec_or_zero(v) -> np.ndarray:
    arr = np.zeros(3) if v is None else np.asarray(v, float).reshape(3)
    return arr if np.all(np.isfinite(arr)) else np.zeros(3)


def polytope_to_msg(p: Polytope, stamp_ns: int, frame_id: str) -> ReachablePolytope:
    """``p`` as a ReachablePolytope stamped ``stamp_ns`` in ``frame_id`` (the prefixed base frame).

    Geometry is sent only for OK/DEGENERATE polytopes whose numbers are all finite; otherwise
    the status becomes FAILED (non-finite numbers) or stays EMPTY/FAILED with no geometry.
    """
    msg = ReachablePolytope()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    msg.frame = p.frame
    msg.kind = KIND_TO_MSG.get(p.kind, ReachablePolytope.KIND_FRAME)
    msg.horizon = float(p.horizon) if np.isfinite(p.horizon) else 0.0
    msg.tolerance = float(p.tolerance) if np.isfinite(p.tolerance) else 0.0
    msg.current_position = _point(_vec_or_zero(p.current_position))
    msg.free_position = _point(_vec_or_zero(p.free_position))
    status, message = int(p.status), p.status_message
    if status in (Status.OK, Status.DEGENERATE) and not p.is_finite():
        status, message = int(Status.FAILED), "non-finite numbers in the result"
    msg.status, msg.status_message = status, message
    msg.lp_count = int(p.lp_count)
    msg.compute_time = float(p.compute_ms) * 1e-3 if np.isfinite(p.compute_ms) else 0.0
    if status not in (Status.OK, Status.DEGENERATE):
        return msg  # EMPTY / FAILED: no geometry, volume 0
    msg.vertices = points_from_array(p.vertices)
    msg.triangles = np.asarray(p.triangles, dtype=np.uint32).reshape(-1)
    msg.normals = vectors_from_array(p.normals)
    msg.offsets = np.asarray(p.offsets, dtype=float).reshape(-1)
    msg.volume = float(p.volume) if status == Status.OK else 0.0
    msg.max_gap = float(p.max_gap)
    return msg


def polytope_from_msg(msg: ReachablePolytope) -> Polytope:
    """The core Polytope of a ReachablePolytope (``torques`` are not transported: empty)."""
    def arr(points) -> np.ndarray:
        return np.array([[q.x, q.y, q.z] for q in points], float).reshape(-1, 3)

    return Polytope(
        vertices=arr(msg.vertices),
        triangles=np.asarray(msg.triangles, dtype=np.int64).reshape(-1, 3),
        normals=arr(msg.normals),
        offsets=np.asarray(msg.offsets, float).reshape(-1),
        volume=float(msg.volume),
        status=Status(int(msg.status)),
        status_message=msg.status_message,
        frame=msg.frame,
        base_frame=msg.header.frame_id,
        kind=MSG_TO_KIND.get(int(msg.kind), "frame"),
        horizon=float(msg.horizon),
        tolerance=float(msg.tolerance),
        lp_count=int(msg.lp_count),
        max_gap=float(msg.max_gap),
        iterations=0,
        compute_ms=float(msg.compute_time) * 1e3,
        torques=np.zeros((len(msg.vertices), 0)),
        current_position=np.array([msg.current_position.x, msg.current_position.y,
                                   msg.current_position.z]),
        free_position=np.array([msg.free_position.x, msg.free_position.y, msg.free_position.z]),
        converged=int(msg.status) == Status.OK and msg.max_gap <= msg.tolerance,
    )


def polytopes_to_array_msg(polytopes: Iterable[Polytope | ReachablePolytope], stamp_ns: int,
                           frame_id: str) -> ReachablePolytopeArray:
    """Several polytopes of one state; items already converted (ReachablePolytope) are reused."""
    msg = ReachablePolytopeArray()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    msg.polytopes = [p if isinstance(p, ReachablePolytope) else polytope_to_msg(p, stamp_ns,
                                                                                frame_id)
                     for p in polytopes]
    return msg


def polytopes_from_array_msg(msg: ReachablePolytopeArray) -> list[Polytope]:
    return [polytope_from_msg(m) for m in msg.polytopes]


# ----------------------------------------------------------------------------- planes
@dataclass(frozen=True)
class PlanesReading:
    """Planes of one EnvironmentPlanes message as unit-normal ``A x <= b`` (eq. 8)."""

    planes: Planes | None  # the valid planes (None when there are none)
    rejected: list[str] = field(default_factory=list)  # one reason per rejected plane
    frame_id: str = ""

    def __len__(self) -> int:
        return 0 if self.planes is None else len(self.planes)


def planes_from_msg(msg: EnvironmentPlanes) -> PlanesReading:
    """EnvironmentPlanes -> ``A x <= b``: plane ``c`` allows ``c0 x + c1 y + c2 z + c3 <= 0``,
    i.e. ``a = c[:3]``, ``b = -c3`` (normalised by core ``Planes``, which also decides what is
    malformed, exactly as for the ``planes`` parameter). A malformed plane is rejected (listed in
    ``rejected``); the others are kept."""
    kept, rejected = [], []
    for i, plane in enumerate(msg.planes):
        c = np.asarray(plane.coef, float)
        try:
            Planes(c[None, :3], -c[3:])
        except PlaneError as exc:
            rejected.append(f"plane {i} {c.tolist()}: {str(exc).replace('plane 0 ', '')}")
            continue
        kept.append(c)
    planes = None
    if kept:
        rows = np.array(kept)
        planes = Planes(rows[:, :3], -rows[:, 3])
    return PlanesReading(planes=planes, rejected=rejected, frame_id=msg.header.frame_id)


def planes_to_msg(A: np.ndarray, b: np.ndarray, stamp_ns: int = 0, frame_id: str = ""
                  ) -> EnvironmentPlanes:
    """``A x <= b`` -> EnvironmentPlanes (``coef = [a, -b]``)."""
    msg = EnvironmentPlanes()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    A = np.asarray(A, float).reshape(-1, 3)
    b = np.asarray(b, float).reshape(-1)
    msg.planes = [Plane(coef=[float(a[0]), float(a[1]), float(a[2]), float(-bi)])
                  for a, bi in zip(A, b)]
    return msg


# ----------------------------------------------------------------------------- joint states
def joint_state_fields(msg: JointState) -> tuple[list[str], Sequence[float], Sequence[float], int]:
    """(names, positions, velocities, stamp_ns) of a JointState, as app.joint_input expects."""
    return list(msg.name), msg.position, msg.velocity, stamp_to_ns(msg.header.stamp)


def joint_state_msg(names: Sequence[str], position: Sequence[float],
                    velocity: Sequence[float] = (), stamp_ns: int = 0) -> JointState:
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.name = list(names)
    msg.position = [float(v) for v in position]
    msg.velocity = [float(v) for v in velocity]
    return msg
