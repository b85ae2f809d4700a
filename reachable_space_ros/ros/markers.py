"""visualization_msgs/MarkerArray of reachable-space polytopes, valid for rviz2 and Foxglove.

API (the node and bag/replay call it; viz/render uses the mesh helpers):

- ``MarkerStyle.from_config(config, role)``: colours and sizes of one role ("ee", "envelope",
  "cube") from the ``markers.*`` parameters.
- ``marker_namespace(p) -> str``: ``"<kind>/<frame>"``, e.g. ``"frame/panda_hand_tcp"``.
- ``write_polytope_markers(w, p, stamp_ns, frame_id, style, ns=None)``: the 4 markers of one
  polytope with fixed ids in its namespace, into a ros/cdr.py writer: 0 mesh (TRIANGLE_LIST),
  1 edges (LINE_LIST of the facet boundaries), 2 vertices (SPHERE_LIST), 3 volume text
  (TEXT_VIEW_FACING). Markers that do not apply (EMPTY/FAILED polytope, vertices or text
  switched off) are DELETE actions with the same ns/id, so rviz2 updates in place without
  flicker and never shows a stale polytope.
- ``marker_array_cdr(items, stamp_ns, frame_id, clear=()) -> bytes``: a serialized MarkerArray;
  ``items`` are ``(polytope, style)`` pairs; the 4 ids of each namespace in ``clear`` are
  deleted.
- ``mesh_triangles``, ``facet_edges``: what is drawn (shared with viz/render.py).
- ``TickMarkers``: the one stateful piece, shared by the node and the offline replay: the
  MarkerArray of one engine tick (end effector, envelopes, cube) that also deletes the namespaces
  of polytopes no longer published (rviz2 keeps showing a marker until it is deleted).

Every marker: stamped like its polytope, identity pose (unit quaternion), lifetime 0, frame_locked
false, colour alpha > 0, finite points, per-type non-zero scale (TRIANGLE_LIST scale 1 since rviz
scales the points by it; LINE_LIST scale.x = width; SPHERE_LIST x=y=z = diameter; TEXT scale.z
= height). Written as CDR straight from the arrays (ros/cdr.py): a tick's markers carry
hundreds of points, which as message objects cost ~0.6 ms per tick.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from visualization_msgs.msg import Marker

from reachable_space_ros.app.config import default
from reachable_space_ros.core.polytope import Polytope, Status

from . import _cdr
from .cdr import CdrWriter, encoded

MESH_ID, EDGES_ID, VERTICES_ID, TEXT_ID = 0, 1, 2, 3
MARKER_IDS = (MESH_ID, EDGES_ID, VERTICES_ID, TEXT_ID)
# the Marker constants read once (each read of a rosidl class constant is a property call)
_TRIANGLE_LIST, _LINE_LIST, _SPHERE_LIST, _TEXT_VIEW_FACING = (
    Marker.TRIANGLE_LIST, Marker.LINE_LIST, Marker.SPHERE_LIST, Marker.TEXT_VIEW_FACING)
_ADD, _DELETE = Marker.ADD, Marker.DELETE


@dataclass(frozen=True)
class MarkerStyle:
    """Colours (RGBA) and sizes [m] of one polytope's markers."""

    # defaults: the node parameters' (app/config.py PARAMETERS, the one table)
    mesh_color: tuple[float, ...] = default("markers.mesh_color")
    edge_color: tuple[float, ...] = default("markers.edge_color")
    text_color: tuple[float, ...] = default("markers.text_color")
    edge_width: float = default("markers.edge_width")
    show_vertices: bool = default("markers.show_vertices")
    vertex_size: float = default("markers.vertex_size")
    show_volume: bool = default("markers.show_volume")
    text_size: float = default("markers.text_size")

    @classmethod
    def from_config(cls, config, role: str = "ee") -> MarkerStyle:
        """Style of ``role`` ("ee", "envelope" or "cube") from an app.config.NodeConfig."""
        mesh = {"ee": config.markers_mesh_color, "envelope": config.markers_envelope_color,
                "cube": config.markers_cube_color}[role]
        return cls(mesh_color=tuple(mesh), edge_color=tuple(config.markers_edge_color),
                   text_color=tuple(config.markers_text_color),
                   edge_width=config.markers_edge_width,
                   show_vertices=config.markers_show_vertices,
                   vertex_size=config.markers_vertex_size,
                   show_volume=config.markers_show_volume and role != "cube",
                   text_size=config.markers_text_size)


def marker_namespace(p: Polytope) -> str:
    return f"{p.kind}/{p.frame}"


_IDENTITY_POSE = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])  # position, quaternion x y z w
_WHITE = (1.0, 1.0, 1.0, 1.0)
_NO_POINTS = np.zeros((0, 3))
# the unused members around `text`, encoded once (4-byte types and strings only)
_BEFORE_TEXT = encoded(lambda w: (
    w.u32(0),            # colors: none (one colour per marker)
    w.string(""),        # texture_resource
    w.header(0, ""),     # texture (sensor_msgs/CompressedImage): header, format, data
    w.string(""), w.u32(0),
    w.u32(0)))           # uv_coordinates
_AFTER_TEXT = encoded(lambda w: (
    w.string(""),        # mesh_resource
    w.string(""),        # mesh_file (visualization_msgs/MeshFile): filename, data
    w.u32(0),
    w.u8(0)))            # mesh_use_embedded_materials


@lru_cache(maxsize=256)
def _marker_names(frame_id: str, ns: str, marker_id: int, marker_type: int,
                  action: int) -> bytes:
    """The members after the stamp up to the pose: header.frame_id, ns, id, type, action (4-byte
    types and strings: the same bytes at any 4-aligned offset)."""
    return encoded(lambda w: (w.string(frame_id), w.string(ns), w.i32(marker_id),
                              w.i32(marker_type), w.i32(action)))


@lru_cache(maxsize=64)
def _marker_color(color: tuple[float, ...]) -> bytes:
    """color (4 float32), lifetime 0 (forever: the next result replaces it in place) and
    frame_locked false."""
    return encoded(lambda w: (w.f32s(color), w.time(0), w.u8(0)))


@lru_cache(maxsize=64)
def _marker_text(text: str) -> bytes:
    """The members from ``colors`` to the end, around ``text``."""
    return encoded(lambda w: (w.block(_BEFORE_TEXT), w.string(text), w.block(_AFTER_TEXT)))


@lru_cache(maxsize=64)
def _identity_pose_scale(scale: float) -> bytes:
    """The 10 float64 of an identity pose and a uniform scale (for ``CdrWriter.block(_, 8)``)."""
    out = np.empty(10)
    out[:7] = _IDENTITY_POSE
    out[7:] = scale
    return out.astype("<f8").tobytes()


# the members of every DELETE marker but its names: identity pose, scale 1, white, no text
_DELETE_POSE_SCALE = _identity_pose_scale(1.0)
_DELETE_COLOR = _marker_color(_WHITE)
_NO_TEXT = _marker_text("")


@lru_cache(maxsize=256)
def _delete_names(frame_id: str, ns: str) -> tuple[bytes, ...]:
    """The names block of the DELETE of each of MARKER_IDS in namespace ``ns``."""
    return tuple(_marker_names(frame_id, ns, i, _TRIANGLE_LIST, _DELETE) for i in MARKER_IDS)


def _write_delete(w: CdrWriter, names: bytes, stamp_ns: int) -> None:
    """One DELETE marker (``names`` from ``_delete_names``), as one ``CdrWriter.marker`` call
    (ros/_cdr.c: the fields of Marker.msg in order, the constant runs as cached blocks)."""
    w.marker(stamp_ns, names, _DELETE_POSE_SCALE, _DELETE_COLOR, _NO_POINTS, _NO_TEXT)


@lru_cache(maxsize=256)
def _polytope_blocks(frame_id: str, ns: str, style: MarkerStyle) -> tuple:
    """The constant blocks of one polytope's 4 markers (looked up once per polytope instead of
    three caches per marker): per id of an ADD, its (names, pose_scale, colour) (the text's
    pose_scale None: it follows the polytope)."""
    def add(marker_id: int, marker_type: int, scale: float | None,
            color: tuple[float, ...]) -> tuple:
        return (_marker_names(frame_id, ns, marker_id, marker_type, _ADD),
                None if scale is None else _identity_pose_scale(scale),
                _marker_color(tuple(color)))
    return (add(MESH_ID, _TRIANGLE_LIST, 1.0, style.mesh_color),
            add(EDGES_ID, _LINE_LIST, style.edge_width, style.edge_color),
            add(VERTICES_ID, _SPHERE_LIST, style.vertex_size, style.edge_color),
            add(TEXT_ID, _TEXT_VIEW_FACING, None, style.text_color))


def _flat_polygon(vertices: np.ndarray) -> np.ndarray:
    """Indices of a flat convex point set ordered around its centroid (in its best-fit plane)."""
    centred = vertices - vertices.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    uv = centred @ vt[:2].T
    return np.argsort(np.arctan2(uv[:, 1], uv[:, 0]))


def mesh_triangles(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(F, 3) triangles to draw: the hull's, or a two-sided fan for a flat polygon."""
    if len(triangles):
        return triangles
    if len(vertices) < 3:
        return np.zeros((0, 3), dtype=np.int64)
    order = _flat_polygon(vertices)
    fan = np.array([[order[0], order[i], order[i + 1]] for i in range(1, len(order) - 1)])
    return np.vstack([fan, fan[:, ::-1]])  # both windings: visible from either side


def facet_edges(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(E, 2) edges bounding the facets: triangle edges minus those inside a coplanar facet
    (an edge shared by two triangles with the same normal)."""
    if not len(triangles):
        if len(vertices) == 2:
            return np.array([[0, 1]])
        if len(vertices) < 2:
            return np.zeros((0, 2), dtype=np.int64)
        order = _flat_polygon(vertices)
        return np.stack([order, np.roll(order, -1)], axis=1)
    # ros/_cdr.c: each triangle's unit normal (the cross product d1 x d2 as np.cross computes
    # it, over its norm); the 3F undirected edges (low, high) sorted stably by (low, high); an
    # edge equal to the next one is shared: kept when its two triangles' normals differ (dot <
    # 1 - 1e-6, a crease), then the unshared (boundary) edges, each group in sorted order
    t = np.ascontiguousarray(triangles, dtype=np.int64).reshape(-1, 3)
    return np.frombuffer(_cdr.facet_edges_raw(np.ascontiguousarray(vertices, "<f8"), t),
                         np.int64).reshape(-1, 2)


def _drawable(p: Polytope, finite: bool | None = None) -> bool:
    return (p.status in (Status.OK, Status.DEGENERATE) and len(p.vertices) > 0
            and (p.is_finite() if finite is None else finite))


def write_polytope_markers(w: CdrWriter, p: Polytope, stamp_ns: int, frame_id: str,
                           style: MarkerStyle, ns: str | None = None,
                           finite: bool | None = None) -> None:
    """The 4 markers (ids 0-3) of ``p`` in namespace ``ns`` (default ``marker_namespace(p)``);
    ``finite``: ``p.is_finite()`` when the caller knows it already (None: checked here).
    Each marker is one ``CdrWriter.marker`` call with the constant blocks of
    ``_polytope_blocks`` (an ADD) or ``_delete_names`` (a DELETE)."""
    ns = ns or marker_namespace(p)
    mesh, edges_, vertices_, text = _polytope_blocks(frame_id, ns, style)
    deletes = _delete_names(frame_id, ns)
    marker = w.marker
    if not _drawable(p, finite):
        for names in deletes:
            _write_delete(w, names, stamp_ns)
        return
    verts = np.asarray(p.vertices, float).reshape(-1, 3)
    triangles = np.asarray(p.triangles, np.int64).reshape(-1, 3)
    tris = mesh_triangles(verts, triangles)
    if len(tris):
        marker(stamp_ns, mesh[0], mesh[1], mesh[2], verts, _NO_TEXT, tris)
    else:
        _write_delete(w, deletes[MESH_ID], stamp_ns)
    edges = facet_edges(verts, triangles)
    if len(edges):
        marker(stamp_ns, edges_[0], edges_[1], edges_[2], verts, _NO_TEXT, edges)
    else:
        _write_delete(w, deletes[EDGES_ID], stamp_ns)
    if style.show_vertices:
        marker(stamp_ns, vertices_[0], vertices_[1], vertices_[2], verts, _NO_TEXT)
    else:
        _write_delete(w, deletes[VERTICES_ID], stamp_ns)
    if style.show_volume:  # above the vertices: their mean x, y and max z + 1.5 size (in C)
        marker(stamp_ns, text[0], _cdr.text_pose(verts, style.text_size), text[2], _NO_POINTS,
               _marker_text(f"{p.frame}: {float(p.volume) * 1e3:.3g} L"))
    else:
        _write_delete(w, deletes[TEXT_ID], stamp_ns)


def marker_array_cdr(items: Sequence[tuple[Polytope, MarkerStyle]], stamp_ns: int,
                     frame_id: str, clear: Sequence[str] = (),
                     finite: Sequence[bool | None] = ()) -> bytes:
    """One serialized MarkerArray for several polytopes; namespaces in ``clear`` are deleted;
    ``finite``: each item's ``is_finite()`` when known (missing: checked)."""
    w = CdrWriter()
    w.u32(len(MARKER_IDS) * (len(items) + len(clear)))
    for i, (p, style) in enumerate(items):
        write_polytope_markers(w, p, stamp_ns, frame_id, style,
                               finite=finite[i] if i < len(finite) else None)
    for ns in clear:
        for names in _delete_names(frame_id, ns):
            _write_delete(w, names, stamp_ns)
    return w.data()


class TickMarkers:
    """MarkerArrays of successive ticks, deleting namespaces that stopped being published."""

    def __init__(self) -> None:
        self._shown: set[str] = set()
        self._styles_of = None  # the config the cached styles were built from
        self._styles: dict[str, MarkerStyle] = {}

    def _style(self, config, role: str) -> MarkerStyle:
        if config is not self._styles_of:  # configs are immutable: a change is a new object
            self._styles_of = config
            self._styles = {r: MarkerStyle.from_config(config, r)
                            for r in ("ee", "envelope", "cube")}
        return self._styles[role]

    def tick(self, result, stamp_ns: int, frame_id: str, config,
             finite: Sequence[bool | None] = ()) -> bytes:
        """Serialized markers of an engine ``TickResult`` (polytopes in order, first = end
        effector; ``finite``: their ``is_finite()`` when known)."""
        items = [(p, self._style(config, "ee" if i == 0 else "envelope"))
                 for i, p in enumerate(result.polytopes)]
        if result.cube is not None:
            items.append((result.cube, self._style(config, "cube")))
        shown = {marker_namespace(p) for p, _ in items}
        stale = sorted(self._shown - shown) if self._shown != shown else []
        self._shown = shown
        return marker_array_cdr(items, stamp_ns, frame_id, clear=stale, finite=finite)

    def clear(self, stamp_ns: int, frame_id: str) -> bytes | None:
        """DELETE everything still shown (markers switched off); None when nothing is shown."""
        if not self._shown:
            return None
        stale, self._shown = sorted(self._shown), set()
        return marker_array_cdr([], stamp_ns, frame_id, clear=stale)
