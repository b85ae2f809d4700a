"""Convex hull of a 3-D point cloud as a mesh plus a minimal H-representation.

`convex_hull(points)` returns both representations of CH(points):
- V-rep: the hull vertices and triangles wound counter-clockwise seen from outside
  ((v1 - v0) x (v2 - v0) points outward);
- H-rep: one unit normal n_k and offset d_k per facet, {x | n_k . x <= d_k}; qhull triangulates
  every facet, so coplanar triangles are merged back into one facet here.

Lower-dimensional inputs never raise: a flat cloud gives dimension 2 (a polygon: its fan
triangulation, the two plane normals +-w and one in-plane normal per edge), a collinear one
dimension 1 (a segment) and a single point dimension 0. In every case the H-rep describes the
lower-dimensional set exactly, so an outer loop (ICHM) can treat all dimensions alike.

`hull_facets(points)` is the cheap part of it (H-rep and vertex indices only, no mesh), for loops
that re-hull often; `FacetSet.geometry()` completes it into a HullGeometry without re-hulling.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

__all__ = ["HullError", "HullGeometry", "FacetSet", "convex_hull", "hull_facets"]


class HullError(ValueError):
    """The input cannot be hulled (no points, NaN)."""


@dataclass(frozen=True)
class HullGeometry:
    """Both representations of a convex hull (see the module docstring)."""

    vertices: np.ndarray        # (N, 3)
    triangles: np.ndarray       # (F, 3) int indices into vertices, outward winding
    normals: np.ndarray         # (K, 3) unit outward facet normals
    offsets: np.ndarray         # (K,) n_k . x <= offsets_k
    volume: float
    dimension: int              # affine dimension of the hull: 0..3
    source_indices: np.ndarray  # (N,) index of each vertex in the input points
    triangle_facets: np.ndarray  # (F,) the H-rep facet each triangle lies in


@dataclass(frozen=True)
class FacetSet:
    """H-rep of CH(points) plus what is needed to build the mesh later (`geometry()`)."""

    normals: np.ndarray         # (K, 3) unit, one per merged facet
    offsets: np.ndarray         # (K,)
    vertex_indices: np.ndarray  # (N,) hull vertices, as indices into the points
    dimension: int
    points: np.ndarray
    _qhull: ConvexHull | None = None
    _rep: np.ndarray | None = None       # representative triangle of each qhull triangle
    _geometry: HullGeometry | None = None

    def geometry(self) -> HullGeometry:
        """The full HullGeometry (outward triangles, facet of each triangle)."""
        if self._geometry is not None:
            return self._geometry
        return _mesh3(self)


def _triangle_normals(p: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(v1 - v0) x (v2 - v0) of each triangle s (F, 3) of points p (np.cross is slow here)."""
    a = p[s[:, 1]] - p[s[:, 0]]
    b = p[s[:, 2]] - p[s[:, 0]]
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _coplanar_representatives(points: np.ndarray, simplices: np.ndarray, eq: np.ndarray,
                              tol: float) -> np.ndarray:
    """For each triangle, the first triangle lying in the same plane (within `tol` metres).

    Triangles i and j are coplanar when j's three vertices are within `tol` of i's plane and
    the normals agree in sign. A distance test, not a normal test: with joggled input tiny
    triangles have noisy normals but their vertices are exact.
    """
    n = eq[:, :3]
    dist = np.einsum("id,jkd->ijk", n, points[simplices]) + eq[:, 3, None, None]
    same = (np.abs(dist).max(axis=2) <= tol) & (n @ n.T > 0.0)
    rep = np.argmax(same, axis=1)  # same[i, i] holds, so a representative always exists
    while True:  # a chain i ~ j ~ k (rep[i] = j, rep[j] = k): point everything at the root
        root = rep[rep]
        if (root == rep).all():
            return rep
        rep = root


def _facets3(points: np.ndarray, merge_tolerance: float, flat_tolerance: float,
             joggle: bool, force: bool = False) -> FacetSet | None:
    """Full-dimensional H-rep with qhull; None when the cloud may be flat (unless `force`).

    Flatness test: a body of minimal width w satisfies V <= w A / 2 (A: surface area), so
    2V/A > flat_tolerance proves it is thicker than flat_tolerance; otherwise the caller decides
    from the principal extents. `joggle` runs qhull with QJ: ~2x faster on the coplanar-rich
    clouds of ICHM (no facet merging inside qhull); planes move by ~1e-11 m.
    """
    hull = ConvexHull(points, qhull_options="QJ" if joggle else None)
    if not force and 2.0 * hull.volume <= flat_tolerance * hull.area:
        return None
    eq = hull.equations  # unit outward normals: n.x + eq[:, 3] <= 0
    rep = _coplanar_representatives(points, hull.simplices, eq, merge_tolerance)
    first = np.flatnonzero(rep == np.arange(rep.size))
    return FacetSet(normals=eq[first, :3], offsets=-eq[first, 3], vertex_indices=hull.vertices,
                    dimension=3, points=points, _qhull=hull, _rep=rep)


def _mesh3(fs: FacetSet) -> HullGeometry:
    hull, points = fs._qhull, fs.points
    simplices = hull.simplices
    eq = hull.equations
    flip = np.einsum("ij,ij->i", _triangle_normals(points, simplices), eq[:, :3]) < 0
    if flip.any():
        simplices = simplices.copy()
        simplices[flip, 1], simplices[flip, 2] = simplices[flip, 2], simplices[flip, 1].copy()
    first = np.flatnonzero(fs._rep == np.arange(fs._rep.size))
    inverse = np.searchsorted(first, fs._rep)
    verts = fs.vertex_indices
    unit = eq[first, :3]
    offsets = (points[verts] @ unit.T).max(axis=0)  # every vertex satisfies the H-rep exactly
    remap = np.empty(points.shape[0], dtype=np.intp)
    remap[verts] = np.arange(verts.size)
    return HullGeometry(
        vertices=points[verts], triangles=remap[simplices], normals=unit, offsets=offsets,
        volume=float(hull.volume), dimension=3, source_indices=verts,
        triangle_facets=inverse)


def _principal_axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centroid, principal axes (rows, by decreasing extent) and the extent along each."""
    center = points.mean(axis=0)
    centered = points - center
    _, _, vt = np.linalg.svd(centered, full_matrices=False)
    if vt.shape[0] < 3:  # fewer than 3 points: complete the basis
        q, _ = np.linalg.qr(np.vstack([vt, np.eye(3)]).T)
        vt = q.T[:3]
    proj = centered @ vt.T
    extent = proj.max(axis=0) - proj.min(axis=0)
    order = np.argsort(-extent)
    return center, vt[order], extent[order]


def _hull2(points: np.ndarray, center: np.ndarray, axes: np.ndarray) -> HullGeometry:
    """Flat cloud: polygon in the plane spanned by axes[0], axes[1] with normal axes[2]."""
    u, v, w = axes
    uv = (points - center) @ np.stack([u, v]).T
    hull = ConvexHull(uv)
    ring = hull.vertices  # counter-clockwise in (u, v)
    m = ring.size
    # make (u, v, w) right-handed so CCW in (u, v) is CCW seen from +w
    if np.dot(np.cross(u, v), w) < 0:
        w = -w
    tri = np.stack([np.zeros(m - 2, dtype=np.intp), np.arange(1, m - 1), np.arange(2, m)], axis=1)
    e = uv[np.roll(ring, -1)] - uv[ring]
    n2 = np.stack([e[:, 1], -e[:, 0]], axis=1)
    n2 /= np.linalg.norm(n2, axis=1, keepdims=True)
    edge_normals = n2[:, :1] * u + n2[:, 1:] * v
    normals = np.vstack([w, -w, edge_normals])
    verts = points[ring]
    offsets = (verts @ normals.T).max(axis=0)
    return HullGeometry(
        vertices=verts, triangles=tri, normals=normals, offsets=offsets, volume=0.0,
        dimension=2, source_indices=ring, triangle_facets=np.zeros(m - 2, dtype=np.intp))


def _hull_low(points: np.ndarray, center: np.ndarray, axes: np.ndarray, dim: int) -> HullGeometry:
    """Segment (dim 1) or point (dim 0): vertices plus a box-like exact H-rep."""
    if dim == 1:
        s = (points - center) @ axes[0]
        idx = np.array([int(np.argmin(s)), int(np.argmax(s))])
    else:
        idx = np.array([0])
    verts = points[idx]
    normals = np.vstack([axes, -axes])
    offsets = (verts @ normals.T).max(axis=0)
    return HullGeometry(
        vertices=verts, triangles=np.zeros((0, 3), dtype=np.intp), normals=normals,
        offsets=offsets, volume=0.0, dimension=dim, source_indices=idx,
        triangle_facets=np.zeros(0, dtype=np.intp))


def _as_facets(g: HullGeometry, points: np.ndarray) -> FacetSet:
    return FacetSet(normals=g.normals, offsets=g.offsets, vertex_indices=g.source_indices,
                    dimension=g.dimension, points=points, _geometry=g)


def hull_facets(points, *, flat_tolerance: float = 1e-9, merge_tolerance: float = 1e-9,
                joggle: bool = False) -> FacetSet:
    """H-rep and vertex indices of CH(points) (module docstring); see `convex_hull`.
    `joggle`: qhull option QJ (faster, planes exact to ~1e-11 m; see _facets3)."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] == 0:
        raise HullError(f"need an (N, 3) array with N >= 1, got shape {pts.shape}")
    if not np.isfinite(pts).all():
        raise HullError("points contain NaN or inf")
    qhull_ok = pts.shape[0] >= 4
    if qhull_ok:
        try:
            fs = _facets3(pts, merge_tolerance, flat_tolerance, joggle)
            if fs is not None:
                return fs
        except QhullError:
            qhull_ok = False  # flat at qhull's own precision
    center, axes, extent = _principal_axes(pts)
    dim = int(np.count_nonzero(extent > flat_tolerance))
    if dim == 3 and qhull_ok:  # thin but not flat: the qhull result stands
        return _facets3(pts, merge_tolerance, flat_tolerance, joggle, force=True)
    dim = min(dim, 2)
    if dim == 2:
        try:
            return _as_facets(_hull2(pts, center, axes), pts)
        except QhullError:
            dim = 1
    return _as_facets(_hull_low(pts, center, axes, dim), pts)


def convex_hull(points, *, flat_tolerance: float = 1e-9, merge_tolerance: float = 1e-9,
                joggle: bool = False) -> HullGeometry:
    """CH(points) with outward triangles and merged facets (module docstring).

    A cloud whose extent across some direction is <= `flat_tolerance` (metres) is treated as
    lower-dimensional; planes equal within `merge_tolerance` are one facet.
    """
    return hull_facets(points, flat_tolerance=flat_tolerance, merge_tolerance=merge_tolerance,
                       joggle=joggle).geometry()
