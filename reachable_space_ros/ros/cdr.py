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

API: ``CdrWriter``: ``u8 / u32 / i32 / f64 / f32s(values) / f64s(values) / string /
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

_HEADER = b"\x00\x01\x00\x00"  # CDR_LE
_U32 = struct.Struct("<I")
_I32 = struct.Struct("<i")
_I32_U32 = struct.Struct("<iI")
_F64 = struct.Struct("<d")
_NS = 1_000_000_000


def sec_nanosec(ns: int) -> tuple[int, int]:
    """The ``(sec, nanosec)`` of a builtin_interfaces/Time (or Duration) of ``ns`` nanoseconds,
    clamped at 0 (the one ns -> stamp conversion of the package)."""
    return divmod(max(int(ns), 0), _NS)


class CdrWriter:
    """Appends CDR-encoded values to one buffer (module docstring)."""

    __slots__ = ("_buf",)

    def __init__(self) -> None:
        self._buf = bytearray(_HEADER)

    def _align(self, size: int) -> None:
        pad = -(len(self._buf) - 4) % size
        if pad:
            self._buf += bytes(pad)

    def u8(self, value: int) -> None:
        self._buf.append(value)

    def u32(self, value: int) -> None:
        self._align(4)
        self._buf += _U32.pack(value)

    def f64(self, value: float) -> None:
        self._align(8)
        self._buf += _F64.pack(value)

    def i32(self, value: int) -> None:
        self._align(4)
        self._buf += _I32.pack(value)

    def f32s(self, values) -> None:
        """Consecutive float32 members (e.g. the r, g, b, a of one ColorRGBA)."""
        self._align(4)
        self._buf += np.ascontiguousarray(values, dtype="<f4").tobytes()

    def f64s(self, values: np.ndarray) -> None:
        """Consecutive float64 members (e.g. the x, y, z of one Point)."""
        self._align(8)
        self._buf += np.ascontiguousarray(values, dtype="<f8").tobytes()

    def string(self, text: str) -> None:
        raw = text.encode()
        self.u32(len(raw) + 1)
        self._buf += raw
        self._buf.append(0)

    def time(self, ns: int) -> None:
        """builtin_interfaces/Time (int32 sec, uint32 nanosec) of ``ns`` >= 0."""
        self._align(4)
        self._buf += _I32_U32.pack(*sec_nanosec(ns))

    def header(self, stamp_ns: int, frame_id: str) -> None:
        """std_msgs/Header."""
        self.time(stamp_ns)
        self.string(frame_id)

    def u32_seq(self, values: np.ndarray) -> None:
        values = np.ascontiguousarray(values, dtype="<u4").reshape(-1)
        self.u32(values.size)
        self._buf += values.tobytes()

    def f64_seq(self, values: np.ndarray) -> None:
        values = np.ascontiguousarray(values, dtype="<f8").reshape(-1)
        self.u32(values.size)
        if values.size:  # no alignment for an empty sequence (as Fast CDR)
            self.f64s(values)

    def xyz_seq(self, points: np.ndarray) -> None:
        """A sequence of geometry_msgs/Point or Vector3 from an (N, 3) array."""
        points = np.ascontiguousarray(points, dtype="<f8").reshape(-1, 3)
        self.u32(len(points))
        if len(points):
            self.f64s(points)

    def block(self, data: bytes, alignment: int = 4) -> None:
        """Pre-encoded members (from ``encoded``) whose padding depends only on the start offset
        modulo ``alignment``: aligned here, then appended as they are."""
        self._align(alignment)
        self._buf += data

    def tell(self) -> int:
        """Bytes written so far, the encapsulation header included."""
        return len(self._buf)

    def data(self) -> bytes:
        return bytes(self._buf)


def encoded(write) -> bytes:
    """The bytes ``write(w)`` appends to a fresh writer (for ``CdrWriter.block``: members made of
    4-byte types, strings and bytes encode the same at any 4-aligned offset)."""
    w = CdrWriter()
    write(w)
    return w.data()[len(_HEADER):]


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
