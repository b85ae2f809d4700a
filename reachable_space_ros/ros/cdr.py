"""Plain little-endian CDR (XCDR1), the serialization of ROS 2 messages, written from numpy.

Why: converting a polytope into rclpy message objects and letting rclpy serialize them costs
~0.3 ms per polytope (one Python object per vertex and normal); writing the bytes directly from
the arrays costs ~20 µs, and ``Publisher.publish(bytes)`` sends them as they are. The output
decodes with rclpy and is byte-identical to rosbags' encoder (zero padding; rclpy leaves
padding bytes uninitialised), tested per message type in test/test_ros_cdr.py.

Rules (OMG CDR as Fast CDR writes it): a 4-byte encapsulation header ``00 01 00 00``; every
primitive aligned to its size (at most 8) relative to the end of that header; a string is a
uint32 length including the terminating NUL, its bytes and the NUL; a sequence is a uint32
count followed by its elements; a struct is its members in order, without padding of its own.

API: ``CdrWriter`` (C, ros/_cdr.c): ``u8 / u32 / i32 / f64 / f32s(values) / f64s(values) / string /
u32_seq(arr) / f64_seq(arr)`` / ``xyz_seq(arr)`` (sequence of Point or Vector3: N x 3 doubles),
``time(ns)`` (builtin_interfaces/Time or Duration; ``sec_nanosec(ns)`` its fields),
``header(stamp_ns, frame_id)``,
``block(bytes)`` (constant members encoded once with ``encoded(write)``); ``tell()`` (bytes so
far); ``data()`` -> bytes.
``CdrReader(data)``: sequential reading (``skip``, ``u32``, ``string``, ``array``) of every
message read from bytes but the joint states (kept hand-unrolled for their name cache);
``read_environment_planes(data) -> (frame_id, rows (k, 4))``: planes read from bytes (a
10,000-plane message decodes in ~0.1 ms instead of ~30 ms of Plane objects);
``read_joint_state(data) -> (names, position, velocity, stamp_ns)``: a sensor_msgs/JointState
read from bytes (the node's and the replay's every joint state: no message object, the name
list decoded once while the names stay the same).
"""
from __future__ import annotations

import struct

import numpy as np

from . import _cdr

_U32 = struct.Struct("<I")
_I32_U32 = struct.Struct("<iI")
_NS = 1_000_000_000


def sec_nanosec(ns: int) -> tuple[int, int]:
    """The ``(sec, nanosec)`` of a builtin_interfaces/Time (or Duration) of ``ns`` nanoseconds,
    clamped at 0 (the one ns -> stamp conversion of the package)."""
    return divmod(max(int(ns), 0), _NS)


# The writer is C (ros/_cdr.c: the same rules, one memcpy per array instead of numpy
# conversions and bytearray appends per member): the node's and the replay's every message.
CdrWriter = _cdr.CdrWriter


def encoded(write) -> bytes:
    """The bytes ``write(w)`` appends to a fresh writer (for ``CdrWriter.block``: members made of
    4-byte types, strings and bytes encode the same at any 4-aligned offset)."""
    w = CdrWriter()
    write(w)
    return w.data()[4:]  # without the encapsulation header


class CdrReader:
    """Sequential reading of little-endian CDR (alignment relative to the 4-byte header);
    ValueError (or struct.error) on truncated or non-little-endian data."""

    def __init__(self, data: bytes) -> None:
        if len(data) < 8 or bytes(data[:2]) != b"\x00\x01":
            raise ValueError("not little-endian CDR")
        self.body = memoryview(data)[4:]
        self.pos = 0

    def skip(self, size: int, alignment: int = 1) -> None:
        self.pos += -self.pos % alignment + size
        if self.pos > len(self.body):
            raise ValueError("truncated message")

    def u32(self) -> int:
        self.pos += -self.pos % 4
        (value,) = _U32.unpack_from(self.body, self.pos)
        self.pos += 4
        return int(value)

    def string(self) -> str:
        length = self.u32()
        if length < 1 or self.pos + length > len(self.body):
            raise ValueError("truncated string")
        text = bytes(self.body[self.pos:self.pos + length - 1]).decode("utf-8", "replace")
        self.pos += length
        return text

    def array(self, dtype: str, count: int, alignment: int) -> np.ndarray:
        if count == 0:   # an empty sequence: no alignment (as Fast CDR)
            return np.zeros(0, dtype=dtype)
        self.pos += -self.pos % alignment
        size = np.dtype(dtype).itemsize * count
        if self.pos + size > len(self.body):
            raise ValueError("truncated sequence")
        values = np.frombuffer(self.body, dtype=dtype, count=count, offset=self.pos)
        self.pos += size
        return values



def read_environment_planes(data: bytes) -> tuple[str, np.ndarray]:
    """(header.frame_id, (k, 4) coefficients) of a serialized EnvironmentPlanes
    (Header{Time stamp, string frame_id}, shape_msgs/Plane[] planes with float64[4] coef).
    Raises ValueError (or struct.error) on truncated or non-little-endian data."""
    r = CdrReader(data)
    r.skip(8)                                                # stamp: int32 sec, uint32 nanosec
    frame_id = r.string()
    count = r.u32()
    return frame_id, r.array("<f8", 4 * count, 8).reshape(count, 4).astype(float)


# the last decoded name[]: (its offset, its bytes, the names); bytes equal at the same offset
# decode to the same names, so the parse is skipped
_last_names: tuple[int, bytes, tuple[str, ...]] = (-1, b"", ())


def _f64_seq(body: memoryview, pos: int) -> tuple[np.ndarray, int]:
    """A float64[] at ``pos`` (4-aligned first): (values, position after it)."""
    pos += -pos % 4
    (count,) = _U32.unpack_from(body, pos)
    pos += 4
    if count == 0:
        return np.zeros(0), pos
    pos += -pos % 8
    end = pos + 8 * count
    if end > len(body):
        raise ValueError(f"truncated float64[]: {count} announced")
    return np.frombuffer(body, dtype="<f8", count=count, offset=pos), end


def _remember_names(start: int, raw: bytes, names: tuple[str, ...]) -> None:
    global _last_names
    _last_names = (start, raw, names)


def read_joint_state(data: bytes) -> tuple[list[str], np.ndarray, np.ndarray, int]:
    """(name, position, velocity, stamp_ns) of a serialized sensor_msgs/JointState
    (Header{Time stamp, string frame_id}, string[] name, float64[] position, velocity, effort;
    effort is not read). Raises ValueError (or struct.error) on truncated, non-little-endian or
    non-UTF-8 data. The arrays are read-only views of ``data``."""
    if len(data) < 16 or bytes(data[:2]) != b"\x00\x01":
        raise ValueError("not little-endian CDR")
    body = memoryview(data)[4:]
    sec, nanosec = _I32_U32.unpack_from(body, 0)
    (length,) = _U32.unpack_from(body, 8)
    pos = 12 + length
    if length < 1 or pos > len(body):
        raise ValueError("truncated frame_id")
    pos += -pos % 4
    start, (cached_at, raw, cached) = pos, _last_names
    if cached_at == start and body[start:start + len(raw)] == raw:
        names, pos = list(cached), start + len(raw)
    else:
        (count,) = _U32.unpack_from(body, pos)
        pos += 4
        names = []
        for _ in range(count):
            pos += -pos % 4
            (length,) = _U32.unpack_from(body, pos)
            pos += 4
            if length < 1 or pos + length > len(body):
                raise ValueError("truncated joint name")
            names.append(bytes(body[pos:pos + length - 1]).decode("utf-8"))
            pos += length
        _remember_names(start, bytes(body[start:pos]), tuple(names))
    position, pos = _f64_seq(body, pos)
    velocity, pos = _f64_seq(body, pos)
    _f64_seq(body, pos)  # effort: checked for truncation like the rest
    return names, position, velocity, int(sec) * _NS + int(nanosec)
