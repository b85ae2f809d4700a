"""Conversions between core objects and ROS messages (stateless functions, no node needed).

API (used by the node and by bag/replay.py):

- ``polytope_to_cdr(p, stamp_ns, frame_id) -> bytes`` (a serialized ReachablePolytope, written
  from the arrays: ros/cdr.py; ``polytope_members(p)`` its members, computed once for several
  messages of the same polytope) and ``polytope_to_msg`` (the same as a message object); a
  polytope with any non-finite number is sent as STATUS_FAILED without geometry (no NaN ever
  reaches a topic). ``polytopes_to_array_cdr(polytopes, stamp_ns, frame_id) -> bytes`` (a
  ReachablePolytopeArray).
- ``polytope_from_msg(msg) -> Polytope`` (geometry, status, kind, metadata; ``torques`` empty)
  and ``polytopes_from_array_msg(msg) -> list[Polytope]``.
- ``planes_from_msg(msg) -> PlanesReading``: EnvironmentPlanes (``c0 x + c1 y + c2 z + c3 <= 0``)
  -> unit-normal ``A x <= b`` with the rejected planes and why; ``planes_to_msg(A, b, stamp_ns,
  frame_id)`` the other way.
- ``joint_state_fields(msg) -> (names, position, velocity, stamp_ns)``; ``joint_state_msg(...)``.
- ``stamp_to_ns(stamp)`` / ``ns_to_stamp(ns)``.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from shape_msgs.msg import Plane

from reachable_space_msgs.msg import EnvironmentPlanes, ReachablePolytope, ReachablePolytopeArray
from reachable_space_ros.core.planes import PlaneError, Planes
from reachable_space_ros.core.polytope import Polytope, Status

from .cdr import CdrWriter, sec_nanosec

KIND_TO_MSG = {"frame": ReachablePolytope.KIND_FRAME,
               "segment": ReachablePolytope.KIND_LINK_SEGMENT,
               "box": ReachablePolytope.KIND_LINK_BOX,
               "arm": ReachablePolytope.KIND_ARM}
MSG_TO_KIND = {v: k for k, v in KIND_TO_MSG.items()}


# ----------------------------------------------------------------------------- stamps
def stamp_to_ns(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> Time:
    sec, nanosec = sec_nanosec(ns)
    return Time(sec=sec, nanosec=nanosec)


# ----------------------------------------------------------------------------- polytopes
def _vec_or_zero(v) -> np.ndarray:
    arr = np.zeros(3) if v is None else np.asarray(v, float).reshape(3)
    # (a sum is finite only when every term is: one add instead of isfinite + all)
    x, y, z = arr.tolist()  # Python floats: inf - inf is nan without a numpy warning
    return arr if math.isfinite(x + y + z) or np.all(np.isfinite(arr)) else np.zeros(3)


def _finite_or_zero(v: float) -> float:
    v = float(v)
    return v if math.isfinite(v) else 0.0


_NO_POINTS = np.zeros((0, 3))
_NO_VALUES = np.zeros(0)


def polytope_members(p: Polytope, finite: bool | None = None) -> tuple:
    """The members of ``p``'s ReachablePolytope after its header, in the order of
    ReachablePolytope.msg (``CdrWriter.polytope``'s tuple: ros/_cdr.c), computed once for any
    number of messages of the same polytope (the node's and the replay's polytope topic and
    their polytope array).

    Geometry is sent only for OK/DEGENERATE polytopes whose numbers are all finite; otherwise
    the status becomes FAILED (non-finite numbers) or stays EMPTY/FAILED with no geometry and
    volume 0. ``finite``: ``p.is_finite()`` when the caller knows it (None: checked here).
    """
    status, message = int(p.status), p.status_message
    if status in (Status.OK, Status.DEGENERATE) and not (
            p.is_finite() if finite is None else finite):
        status, message = int(Status.FAILED), "non-finite numbers in the result"
    geometry = status in (Status.OK, Status.DEGENERATE)
    return (
        p.frame, KIND_TO_MSG.get(p.kind, ReachablePolytope.KIND_FRAME),
        _finite_or_zero(p.horizon), _finite_or_zero(p.tolerance),
        _vec_or_zero(p.current_position), _vec_or_zero(p.free_position),
        p.vertices if geometry else _NO_POINTS, p.triangles if geometry else _NO_VALUES,
        p.normals if geometry else _NO_POINTS, p.offsets if geometry else _NO_VALUES,
        float(p.volume) if status == Status.OK else 0.0,
        float(p.max_gap) if geometry else 0.0, int(p.lp_count),
        _finite_or_zero(p.compute_ms) * 1e-3, status, message)


def write_polytope(w: CdrWriter, p: Polytope, stamp_ns: int, frame_id: str,
                   finite: bool | None = None, members: tuple | None = None) -> None:
    """The ReachablePolytope of ``p`` (stamped ``stamp_ns`` in ``frame_id``, the prefixed base
    frame) into ``w``: its header, then ``polytope_members(p, finite)`` (or ``members``, those
    computed already), in one call of the C writer (``CdrWriter.polytope``)."""
    w.polytope(stamp_ns, frame_id, polytope_members(p, finite) if members is None else members)


def polytope_to_cdr(p: Polytope, stamp_ns: int, frame_id: str,
                    finite: bool | None = None, members: tuple | None = None) -> bytes:
    """``p`` as a serialized ReachablePolytope (``write_polytope``), ready for
    ``Publisher.publish`` or a bag."""
    w = CdrWriter()
    write_polytope(w, p, stamp_ns, frame_id, finite, members)
    return w.data()


def polytopes_to_array_cdr(polytopes: Sequence[Polytope], stamp_ns: int, frame_id: str,
                           finite: Sequence[bool | None] = (),
                           members: Sequence[tuple | None] = ()) -> bytes:
    """Several polytopes of one state as a serialized ReachablePolytopeArray (``finite``: their
    ``is_finite()`` when known; ``members``: their ``polytope_members`` when computed already,
    None for the others)."""
    w = CdrWriter()
    w.header(stamp_ns, frame_id)
    w.u32(len(polytopes))
    for i, p in enumerate(polytopes):
        write_polytope(w, p, stamp_ns, frame_id, finite[i] if i < len(finite) else None,
                       members[i] if i < len(members) else None)
    return w.data()


def polytope_to_msg(p: Polytope, stamp_ns: int, frame_id: str) -> ReachablePolytope:
    """``polytope_to_cdr`` as a message object."""
    return deserialize_message(polytope_to_cdr(p, stamp_ns, frame_id), ReachablePolytope)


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
    ``rejected``); the others are kept. All planes are validated at once; only a message with a
    malformed plane is looked at plane by plane (10,000 planes: ~5 ms instead of ~0.3 s)."""
    rows = np.array([plane.coef for plane in msg.planes], float).reshape(-1, 4)
    return planes_from_rows(rows, msg.header.frame_id)


def planes_from_rows(rows: np.ndarray, frame_id: str = "") -> PlanesReading:
    """The planes of an EnvironmentPlanes given as its (k, 4) ``coef`` rows (see
    planes_from_msg; the node reads them from the message bytes, ros/cdr.py)."""
    if rows.shape[0] == 0:
        return PlanesReading(planes=None, frame_id=frame_id)
    try:
        return PlanesReading(planes=Planes(rows[:, :3], -rows[:, 3]), frame_id=frame_id)
    except PlaneError:
        pass
    kept, rejected = [], []
    for i, c in enumerate(rows):
        try:
            Planes(c[None, :3], -c[3:])
        except PlaneError as exc:
            rejected.append(f"plane {i} {c.tolist()}: {str(exc).replace('plane 0 ', '')}")
            continue
        kept.append(c)
    planes = None
    if kept:
        good = np.array(kept)
        planes = Planes(good[:, :3], -good[:, 3])
    return PlanesReading(planes=planes, rejected=rejected, frame_id=frame_id)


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
