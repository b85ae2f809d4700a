"""The one input path of the node, the offline replay and render: decode -> validate -> engine.

- Joint states: ``read_joint_state(target, data) -> JointInput``: a serialized
  sensor_msgs/JointState (CDR, as a raw subscription or a bag hands it over) is decoded
  (``ros.cdr.read_joint_state`` straight from the bytes; rclpy for anything else), then
  validated by ``target.read`` (``app.engine.ReachableSpaceEngine.read``: app/joint_input.py plus
  the stamp order, counted by the engine). The node calls it in its tick on the one state it
  computes, so the bytes of a state replaced before its tick are never decoded.
- Planes: ``decode_planes(data)`` (serialized EnvironmentPlanes from the node's raw
  subscription or a bag, read straight from the bytes by ros/cdr.py: a 10,000-plane message in
  ~0.1 ms), then ``read_planes(decoded)`` (``ros.messages.planes_from_rows``: malformed planes
  rejected one by one), then ``apply_planes(target, reading)``
  (``ReachableSpaceEngine.apply_environment_planes``: a set in another frame than the base frame
  is ignored, the previous set stays).
- Obstacles: ``decode_obstacles(data)`` (bag bytes; the node's subscription decodes itself),
  then ``read_obstacles(msg, frames)`` (``ros.obstacle_markers.obstacles_from_markers``: markers
  in another frame or malformed are rejected one by one), then ``apply_obstacles(target,
  reading)`` (``ReachableSpaceEngine.set_environment_obstacles``: the message is the whole set).

Whatever a step drops or corrects comes back as an ``InputReport(cause, text)``: the node logs it
(throttled per cause) and counts it, the replay lists it, render skips the input. The texts are
the same everywhere; only the node's log and the replay's report add their context.
"""
from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from reachable_space_ros.app.joint_input import JointReading
from reachable_space_ros.core.obstacles import Obstacle
from reachable_space_ros.core.planes import Planes

from . import cdr
from .cdr import read_environment_planes
from .messages import PlanesReading, joint_state_fields, planes_from_rows
from .obstacle_markers import ObstaclesReading, obstacles_from_markers

#: report causes of this module (the others are app/joint_input.py's problem and note keys)
UNDECODABLE = "undecodable"
PLANE_REJECTED = "plane_rejected"
PLANES_FRAME = "planes_frame"
OBSTACLE_REJECTED = "obstacle_rejected"


class InputTarget(Protocol):
    """What the input path hands its data to (app.engine.ReachableSpaceEngine)."""

    def read(self, names: list[str], position, velocity, stamp_ns: int) -> JointReading: ...

    def apply_environment_planes(self, frame_id: str, planes: Planes | None) -> str | None: ...

    def set_environment_obstacles(self, obstacles: Sequence[Obstacle] | None) -> None: ...


@dataclass(frozen=True)
class InputReport:
    """One input dropped or corrected: a short cause (a counter/throttle key) and a text."""

    cause: str
    text: str


class JointInput(NamedTuple):
    """A joint state through the input path: the reading (None: undecodable) and its stamp.

    A named tuple: built once per computed state on the node's latency path (cheaper than a
    dataclass)."""

    reading: JointReading | None
    stamp_ns: int = 0
    problem: InputReport | None = None  # why the state is not used (None: it is)
    corrections: tuple[InputReport, ...] = ()  # used, with these notes

    @property
    def ok(self) -> bool:
        return self.problem is None


def read_joint_state(target: InputTarget, data: bytes) -> JointInput:
    """Decode the serialized JointState ``data`` and validate it with ``target.read``."""
    try:
        names, position, velocity, stamp_ns = cdr.read_joint_state(data)
    except (ValueError, struct.error):
        # not plain little-endian CDR (or damaged): rclpy decides, and says why
        try:
            msg = deserialize_message(data, JointState)
        except Exception as exc:  # corrupt bytes from a foreign publisher or a damaged bag
            return JointInput(None, problem=InputReport(UNDECODABLE,
                                                        f"joint state not decodable: {exc}"))
        names, position, velocity, stamp_ns = joint_state_fields(msg)
    reading = target.read(names, position, velocity, stamp_ns)
    if not reading.ok:
        return JointInput(reading, stamp_ns, InputReport(str(reading.problem),
                                                         f"joint state ignored: {reading.reason}"))
    if not reading.notes:
        return JointInput(reading, stamp_ns)
    return JointInput(reading, stamp_ns, corrections=tuple(
        InputReport(note, f"joint state used with a correction: {text}")
        for note, text in reading.notes.items()))


def decode_planes(data: bytes) -> tuple[str, np.ndarray] | InputReport:
    """(frame_id, (k, 4) coef rows) of a serialized EnvironmentPlanes, or the report of why it
    cannot be read."""
    try:
        return read_environment_planes(data)
    except (ValueError, struct.error) as exc:
        return InputReport(UNDECODABLE, f"planes not decodable: {exc}")


def read_planes(decoded: tuple[str, np.ndarray]) -> tuple[PlanesReading, list[InputReport]]:
    """The valid planes of a decoded message (``planes_from_rows``) and one report per
    rejected plane."""
    frame_id, rows = decoded
    reading = planes_from_rows(rows, frame_id)
    return reading, [InputReport(PLANE_REJECTED, f"environment plane rejected: {reason}")
                     for reason in reading.rejected]


def decode_obstacles(data: bytes) -> MarkerArray | InputReport:
    """The MarkerArray of serialized ``data``, or the report of why it cannot be read."""
    try:
        return deserialize_message(data, MarkerArray)
    except Exception as exc:
        return InputReport(UNDECODABLE, f"obstacles not decodable: {exc}")


def read_obstacles(msg: MarkerArray, frames: tuple[str, ...]
                   ) -> tuple[ObstaclesReading, list[InputReport]]:
    """The obstacles of ``msg`` in one of ``frames`` (``obstacles_from_markers``) and one report
    per rejected marker."""
    reading = obstacles_from_markers(msg, frames)
    return reading, [InputReport(OBSTACLE_REJECTED, f"environment obstacle rejected: {reason}")
                     for reason in reading.rejected]


def apply_obstacles(target: InputTarget, reading: ObstaclesReading) -> None:
    """Hand the obstacles of one message to ``target`` (they replace the previous set)."""
    target.set_environment_obstacles(reading.obstacles)


def apply_planes(target: InputTarget, reading: PlanesReading) -> InputReport | None:
    """Hand the planes of one message to ``target``; the report when their frame is not the
    base frame (the set is then ignored)."""
    reason = target.apply_environment_planes(reading.frame_id, reading.planes)
    return None if reason is None else InputReport(PLANES_FRAME, reason)


__all__ = ["InputReport", "InputTarget", "JointInput", "OBSTACLE_REJECTED", "PLANES_FRAME",
           "PLANE_REJECTED", "UNDECODABLE", "apply_obstacles", "apply_planes", "decode_obstacles",
           "decode_planes", "read_joint_state", "read_obstacles", "read_planes"]
