"""The polytope as a ``foxglove.SceneUpdate``: Foxglove's own typed 3D scene message.

The live view (viewer/bridge.py) logs one on ``SCENE_TOPIC`` for the latest end-effector
polytope at the display rate, next to the raw ROS messages: one entity per polytope frame
(``id`` = its frame name, so each update replaces the last) holding one triangle list of the
polytope's mesh, each face
coloured on its own: the mesh colour of the markers (``markers.mesh_color``) shaded by the
outward normal of the face's facet under a fixed light (coplanar triangles of one facet share a
colour, so the facets read apart). A polytope without geometry (EMPTY, FAILED) clears its
entity.

``read_polytope_mesh(data)`` reads what the scene needs from a serialized ReachablePolytope
(CDR, the field order of ReachablePolytope.msg) with numpy, without building a message object;
``read_polytope_summary(data)`` only its stamp, volume and status (the arrays skipped: what the
live status needs of every message); ``scene_update(mesh, rgba)`` serializes the SceneUpdate
(protobuf wire format from numpy, logged as bytes on a channel with the SDK's schema).
"""
from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from foxglove import Schema
from foxglove.messages import SceneUpdate

from reachable_space_ros.ros.cdr import CdrReader

SCENE_TOPIC = "/reachable_space/scene"
LIGHT = np.array([0.3, -0.4, 0.866]) / np.linalg.norm([0.3, -0.4, 0.866])  # unit, from above
SHADE_MIN = 0.35  # brightness of a face turned away from the light (1: facing it)

SCENE_SCHEMA: Schema = SceneUpdate.get_schema()  # the SDK's own (protobuf FileDescriptorSet)
_I32_U32 = struct.Struct("<iI")


@dataclass(frozen=True)
class PolytopeMesh:
    """What the scene shows of one ReachablePolytope message."""

    stamp_ns: int
    frame_id: str           # header.frame_id: the (prefixed) base frame
    frame: str              # the robot frame whose reachable space it is
    vertices: np.ndarray    # (n, 3)
    triangles: np.ndarray   # (m, 3) vertex indices, outward
    normals: np.ndarray     # (k, 3) facet normals of the H-rep
    volume: float           # [m^3]
    status: int             # ReachablePolytope.STATUS_*


# the sequences of ReachablePolytope in field order: (dtype, values per element, alignment)
_SEQUENCES = (("<f8", 3, 8), ("<u4", 1, 4), ("<f8", 3, 8), ("<f8", 1, 8))  # V, T, normals, b


def _read(data: bytes, arrays: bool) -> tuple[int, str, str, list[np.ndarray], float, int]:
    """(stamp_ns, frame_id, frame, sequences, volume, status) of a serialized
    ReachablePolytope; the sequences (vertices, triangles, normals, offsets, flat) are read
    only if ``arrays`` (else skipped, bounds still checked, and returned empty)."""
    r = CdrReader(data)
    r.skip(8)
    sec, nanosec = _I32_U32.unpack_from(r.body, 0)
    frame_id = r.string()
    frame = r.string()
    r.skip(1)                               # kind
    r.skip(8 * 8, alignment=8)              # horizon, tolerance, current/free position
    sequences = []
    for dtype, width, alignment in _SEQUENCES:
        count = width * r.u32()
        if arrays:
            sequences.append(r.array(dtype, count, alignment))
        elif count:                         # an empty sequence has no alignment (Fast CDR)
            r.skip(np.dtype(dtype).itemsize * count, alignment)
    volume = float(r.array("<f8", 1, 8)[0])
    r.skip(8, alignment=8)                       # max_gap
    r.skip(4, alignment=4)                       # lp_count
    r.skip(8, alignment=8)                       # compute_time
    status = int(r.array("u1", 1, 1)[0])
    return sec * 1_000_000_000 + nanosec, frame_id, frame, sequences, volume, status


def read_polytope_summary(data: bytes) -> tuple[int, float, int]:
    """(stamp_ns, volume [m^3], status) of a serialized ReachablePolytope, its arrays skipped
    (what the live status needs of every polytope); ValueError on truncated or
    non-little-endian data."""
    stamp_ns, _, _, _, volume, status = _read(data, arrays=False)
    return stamp_ns, volume, status


def read_polytope_mesh(data: bytes) -> PolytopeMesh:
    """The stamp, frames, vertices, triangles, facet normals, volume and status of a
    serialized ReachablePolytope; ValueError on truncated or non-little-endian data."""
    stamp_ns, frame_id, frame, (vertices, triangles, normals, _), volume, status = _read(
        data, arrays=True)
    vertices, normals = vertices.reshape(-1, 3), normals.reshape(-1, 3)
    if triangles.size % 3 or (triangles.size and int(triangles.max()) >= len(vertices)):
        raise ValueError("triangles do not index the vertices")
    return PolytopeMesh(stamp_ns, frame_id, frame, vertices.astype(float),
                        triangles.reshape(-1, 3).astype(np.intp), normals.astype(float),
                        volume, status)


def face_colours(mesh: PolytopeMesh, rgba: Sequence[float]) -> np.ndarray:
    """(m, 4) colour of each triangle: ``rgba`` with its red, green and blue scaled by
    ``SHADE_MIN + (1 - SHADE_MIN) max(0, n.LIGHT)``, n the H-rep normal closest to the
    triangle's own (its facet; the triangle's normal when there is none)."""
    V, T = mesh.vertices, mesh.triangles
    a, b = V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]]
    n = a[:, [1, 2, 0]] * b[:, [2, 0, 1]] - a[:, [2, 0, 1]] * b[:, [1, 2, 0]]  # a x b
    if len(mesh.normals):    # the facet: the H-rep normal closest in direction
        n = mesh.normals[np.argmax(n @ mesh.normals.T, axis=1)]
    else:
        n /= np.maximum(np.sqrt(np.einsum("ij,ij->i", n, n))[:, None], 1e-300)
    shade = SHADE_MIN + (1.0 - SHADE_MIN) * np.clip(n @ LIGHT, 0.0, 1.0)
    colours = np.empty((len(T), 4))
    colours[:, :3] = np.clip(np.asarray(rgba[:3], float) * shade[:, None], 0.0, 1.0)
    colours[:, 3] = float(rgba[3])
    return colours


def _varint(value: int) -> bytes:
    """A protobuf base-128 varint (non-negative ``value``)."""
    out = bytearray()
    while value > 0x7F:
        out.append(value & 0x7F | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


def _field(number: int, payload: bytes) -> bytes:
    """A length-delimited protobuf field (wire type 2): a message, string or bytes."""
    return _varint(number << 3 | 2) + _varint(len(payload)) + payload


def _records(tag: bytes, values: np.ndarray) -> bytes:
    """One length-delimited field ``tag`` per row of ``values`` (n, k): each a message of k
    doubles, fields 1..k (Point3: x, y, z; Color: r, g, b, a), built at once in numpy."""
    n, k = values.shape
    dtype = np.dtype([("tag", "u1"), ("len", "u1")]
                     + [f for i in range(k) for f in ((f"k{i}", "u1"), (f"v{i}", "<f8"))])
    rec = np.empty(n, dtype)
    rec["tag"], rec["len"] = tag[0], 9 * k
    for i in range(k):
        rec[f"k{i}"], rec[f"v{i}"] = (i + 1) << 3 | 1, values[:, i]  # field i+1, 64-bit
    return rec.tobytes()


_POINT_TAG = _varint(2 << 3 | 2)   # TriangleListPrimitive.points
_COLOR_TAG = _varint(4 << 3 | 2)   # TriangleListPrimitive.colors
# TriangleListPrimitive.pose: the identity (position 0; orientation w = 1, fields 2 and 4)
_IDENTITY_POSE = _field(1, _field(1, b"") + _field(2, b"\x21" + struct.pack("<d", 1.0)))


def scene_update(mesh: PolytopeMesh, rgba: Sequence[float]) -> bytes:
    """The serialized ``foxglove.SceneUpdate`` (protobuf, the schema of
    ``SCENE_SCHEMA``): one entity (id: the polytope's frame, frame-locked) with the mesh as a
    triangle list (identity pose, 3 points per triangle), one colour per face
    (``face_colours``); no triangles when the polytope has no geometry. The wire format is
    written directly from the arrays (the SDK's message objects cost one Python object per
    point and colour, ~10x the time)."""
    entity = bytearray()
    sec, nsec = divmod(mesh.stamp_ns, 1_000_000_000)
    stamp = (b"\x08" + _varint(sec) if sec else b"") + (b"\x10" + _varint(nsec) if nsec else b"")
    entity += _field(1, stamp)                                    # timestamp
    entity += _field(2, mesh.frame_id.encode()) + _field(3, mesh.frame.encode())
    entity += b"\x28\x01"                                         # frame_locked = true
    if len(mesh.triangles):
        corners = mesh.vertices[mesh.triangles].reshape(-1, 3)   # 3 points per triangle
        colours = np.repeat(face_colours(mesh, rgba), 3, axis=0)
        primitive = (_IDENTITY_POSE + _records(_POINT_TAG, corners)
                     + _records(_COLOR_TAG, colours))
        entity += _field(12, primitive)                           # triangles
    return _field(2, bytes(entity))                               # entities
